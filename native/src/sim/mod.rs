//! The simulator: what a camera records of a head under the projector's
//! patterns, with ground truth beside it. [`run::simulate`] is the pipeline; each
//! module is one stage or effect, computed only when the scene declares it.

pub mod camera;
pub mod emission;
pub mod indirect;
pub mod irradiance;
pub mod lens_blur;
pub mod light;
pub mod motion;
pub mod pixel_area;
pub mod run;
pub mod skin;
pub mod specular;
pub mod subsurface;
