//! The simulator (issue 3), built up effect by effect. Today: the direct irradiance the
//! projector's patterns put on every camera pixel's surface point, and camera formation
//! (exposure, black level, noise, saturation, quantisation). Still to come:
//! the subsurface integral, indirect light, the capture directory.

pub mod camera;
pub mod irradiance;
pub mod skin;
