//! The simulator (issue 3), built up effect by effect. Today: the direct irradiance the
//! projector's patterns put on every camera pixel's surface point. Still to come:
//! the subsurface integral, indirect light, camera formation, the capture directory.

pub mod irradiance;
