//! One module per subcommand.

#[cfg(feature = "camera")]
pub mod calibrate;
#[cfg(feature = "camera")]
pub mod cameras;
#[cfg(feature = "camera")]
pub mod capture;
pub mod check;
pub mod fit;
pub mod fit_profiles;
pub mod mc_table;
pub mod measure_optics;
pub mod optics;
pub mod patterns;
pub mod profiles;
#[cfg(feature = "camera")]
pub mod project;
pub mod render;
#[cfg(feature = "camera")]
pub mod scan;
pub mod scene;
pub mod simulate;
pub mod site;
pub mod sog;
pub mod stages;
pub mod view;
