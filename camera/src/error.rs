//! What can go wrong with a camera, in terms its user can act on.

use std::fmt;

/// A camera error: what failed, on which camera, and the cause.
#[derive(Debug)]
pub enum CameraError {
    /// No camera with this id or address (or none at all for `None`).
    NotFound {
        /// The id asked for, if any.
        id: Option<String>,
        /// The cameras aravis did find, by id.
        found: Vec<String>,
    },
    /// A GenICam feature the requested setting needs is not available on this camera.
    MissingFeature {
        /// The GenICam feature name.
        feature: String,
        /// What it was needed for.
        needed_for: String,
    },
    /// None of the pixel formats Dipolar reads is offered.
    UnsupportedPixelFormat {
        /// The format asked for, if any.
        asked: Option<String>,
        /// What the camera offers.
        available: Vec<String>,
    },
    /// A value outside what the camera accepts.
    OutOfRange {
        /// The setting.
        setting: String,
        /// The value asked for.
        value: f64,
        /// The camera's bounds.
        min: f64,
        /// The camera's bounds.
        max: f64,
    },
    /// No frame arrived in time (a disconnected camera, or a trigger that never came).
    Timeout {
        /// How long the capture waited, ms.
        waited_ms: u64,
    },
    /// A frame arrived damaged (missing packets, wrong size...).
    BadFrame {
        /// aravis' buffer status.
        status: String,
    },
    /// The camera stopped answering (unplugged, powered off, network gone).
    Lost {
        /// What Dipolar was doing.
        doing: String,
        /// aravis' message.
        message: String,
    },
    /// An aravis call failed.
    Aravis {
        /// What Dipolar was doing.
        doing: String,
        /// aravis' message.
        message: String,
    },
}

impl CameraError {
    pub(crate) fn aravis(doing: impl Into<String>) -> impl FnOnce(glib::Error) -> CameraError {
        let doing = doing.into();
        move |e| {
            let message = e.message().to_string();
            let lost =
                e.matches(aravis::DeviceError::Timeout) || e.matches(aravis::DeviceError::NotConnected);
            if lost { CameraError::Lost { doing, message } } else { CameraError::Aravis { doing, message } }
        }
    }
}

impl fmt::Display for CameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFound { id, found } => {
                match id {
                    Some(id) => write!(f, "no camera `{id}`")?,
                    None => write!(f, "no camera found")?,
                }
                if found.is_empty() {
                    write!(
                        f,
                        " (aravis sees no GenICam device: check the cable, the network interface and the camera's power)"
                    )
                } else {
                    write!(f, " (found: {})", found.join(", "))
                }
            }
            Self::MissingFeature { feature, needed_for } => {
                write!(f, "the camera has no `{feature}` feature, needed for {needed_for}")
            }
            Self::UnsupportedPixelFormat { asked, available } => {
                match asked {
                    Some(a) => write!(f, "pixel format `{a}` is not one Dipolar reads or the camera offers")?,
                    None => write!(f, "the camera offers no pixel format Dipolar reads")?,
                }
                write!(f, " (camera offers: {}; Dipolar reads Mono8/10/12/16 and RGB8)", available.join(", "))
            }
            Self::OutOfRange { setting, value, min, max } => {
                write!(f, "{setting} {value} is outside the camera's range {min} ..= {max}")
            }
            Self::Timeout { waited_ms } => write!(
                f,
                "no frame from the camera within {waited_ms} ms (disconnected, or a trigger that never came)"
            ),
            Self::BadFrame { status } => write!(f, "the camera delivered a damaged frame ({status})"),
            Self::Lost { doing, message } => {
                write!(f, "the camera stopped answering while {doing} ({message}): check its cable and power")
            }
            Self::Aravis { doing, message } => write!(f, "{doing}: {message}"),
        }
    }
}

impl std::error::Error for CameraError {}
