//! GenICam cameras for `dipolar capture`, through aravis (GigE Vision and USB3
//! Vision), and aravis' GigE Vision fake camera run in-process, whose frames a test
//! can render itself.
//!
//! - [`devices`] lists what aravis finds; [`Camera::open`] opens one by id, address
//!   or (with `None`) the first; [`Camera::configure`] chooses a pixel format, region,
//!   gain and trigger, checking each feature with `is_feature_available` first so a
//!   camera without one gets a [`CameraError::MissingFeature`], not a panic;
//!   [`Camera::grab`] sets an exposure, triggers and returns a [`Frame`]: linear
//!   readings as fractions of full scale.
//! - [`FakeGvCamera`] serves aravis' fake camera on 127.0.0.1 with a fill callback, so
//!   a capture goes through the real GigE Vision stack (GVCP control, GVSP stream).
//!
//! Aravis keeps global state (the device list, port 3956 for GigE Vision discovery):
//! [`devices`] serialises its own calls; tests that run fake cameras must run them one
//! at a time.

mod device;
mod error;
mod fake;
mod ffi;
pub mod pixels;

pub use device::{Camera, Configured, Settings, Trigger, devices};
pub use error::CameraError;
pub use fake::{FakeGvCamera, FillRequest, PortLock};
pub use pixels::Frame;

/// A GenICam device as aravis lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    /// The id [`Camera::open`] takes (vendor-model-serial for most cameras).
    pub id: String,
    /// Vendor name.
    pub vendor: String,
    /// Model name.
    pub model: String,
    /// Network address (GigE Vision) or bus address (USB3 Vision).
    pub address: String,
    /// `GigEVision` or `USB3Vision`.
    pub protocol: String,
    /// Physical id (MAC address for GigE Vision).
    pub physical_id: String,
}
