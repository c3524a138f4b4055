//! A GenICam camera opened through aravis: configuration, triggering and frames.

use crate::pixels::{Format, Frame};
use crate::{CameraError, DeviceInfo, ffi};
use aravis::prelude::*;
use std::time::{Duration, Instant};

/// Every GenICam device aravis finds (GigE Vision discovery on every interface, USB3
/// Vision on the bus).
pub fn devices() -> Vec<DeviceInfo> {
    ffi::device_list()
}

/// How frames are triggered.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Trigger {
    /// `TriggerSoftware`, sent by Dipolar when the pattern is on screen.
    #[default]
    Software,
    /// A hardware line (`Line0`, `Line1`...), for rigs whose projector triggers the
    /// camera.
    Line(String),
}

/// What to set before capturing. `None` leaves the camera's current value.
#[derive(Debug, Clone, Default)]
pub struct Settings {
    /// GenICam pixel format name; `None` picks the first of [`Format::preference`] the
    /// camera offers.
    pub pixel_format: Option<String>,
    /// Region `[x, y, width, height]` on the sensor, pixels.
    pub region: Option<[u32; 4]>,
    /// Gain (the camera's unit, usually dB).
    pub gain: Option<f64>,
    /// Trigger source.
    pub trigger: Trigger,
    /// Frame rate cap, Hz (`AcquisitionFrameRate`), for cameras that limit triggered
    /// frames by it.
    pub frame_rate_hz: Option<f64>,
    /// How long to wait for a frame after the trigger, beyond the exposure.
    pub frame_timeout: Duration,
}

/// What the camera was set to.
#[derive(Debug, Clone, PartialEq)]
pub struct Configured {
    /// The pixel format in use.
    pub format: Format,
    /// Region `[x, y, width, height]`.
    pub region: [u32; 4],
    /// Exposure bounds, µs.
    pub exposure_bounds_us: (f64, f64),
    /// Gain in use, if the camera has one.
    pub gain: Option<f64>,
}

/// An open camera. Frames come from [`Camera::grab`] after [`Camera::configure`].
pub struct Camera {
    camera: aravis::Camera,
    info: DeviceInfo,
    stream: Option<aravis::Stream>,
    configured: Option<Configured>,
    trigger: Trigger,
    frame_timeout: Duration,
    payload: usize,
    /// Software triggers sent whose frames have not come back yet: a frame given up on
    /// (timeout) and asked for again may still arrive, after its pattern is gone.
    unanswered: u32,
    /// The camera stopped answering: stopping it would only wait out more timeouts.
    lost: bool,
}

impl Camera {
    /// Opens the camera `id` (an id from [`devices`], or a GigE Vision address), or the
    /// first one aravis finds.
    pub fn open(id: Option<&str>) -> Result<Camera, CameraError> {
        // aravis opens addresses directly; ids need the device list first.
        let listed = devices();
        let camera = aravis::Camera::new(id).map_err(|_| CameraError::NotFound {
            id: id.map(str::to_string),
            found: listed.iter().map(|d| format!("{} ({})", d.id, d.address)).collect(),
        })?;
        let text = |r: Result<glib::GString, glib::Error>| r.map(|s| s.to_string()).unwrap_or_default();
        let info = listed
            .iter()
            .find(|d| Some(d.id.as_str()) == id || Some(d.address.as_str()) == id)
            .cloned()
            .unwrap_or_else(|| DeviceInfo {
                id: text(camera.device_id()),
                vendor: text(camera.vendor_name()),
                model: text(camera.model_name()),
                address: id.unwrap_or_default().to_string(),
                protocol: if camera.is_gv_device() { "GigEVision".into() } else { "USB3Vision".into() },
                physical_id: String::new(),
            });
        Ok(Camera {
            camera,
            info,
            stream: None,
            configured: None,
            trigger: Trigger::Software,
            frame_timeout: Duration::from_secs(2),
            payload: 0,
            unanswered: 0,
            lost: false,
        })
    }

    /// Which camera this is.
    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// Whether the camera has GenICam feature `name` (and it is available now).
    pub fn has(&self, name: &str) -> bool {
        self.camera.is_feature_available(name).unwrap_or(false)
    }

    /// The features capture uses, each with its current value or "-" when absent.
    pub fn features(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let mut put =
            |name: &str, value: Option<String>| out.push((name.to_string(), value.unwrap_or("-".into())));
        let c = &self.camera;
        put(
            "PixelFormat",
            self.has("PixelFormat").then(|| {
                let now = c.pixel_format_as_string().map(|s| s.to_string()).unwrap_or_default();
                let all = c.dup_available_pixel_formats_as_strings().unwrap_or_default();
                format!("{now} (offers {})", all.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "))
            }),
        );
        put("Width x Height", c.region().ok().map(|(x, y, w, h)| format!("{w} x {h} at ({x}, {y})")));
        put("SensorWidth x SensorHeight", c.sensor_size().ok().map(|(w, h)| format!("{w} x {h}")));
        put(
            "ExposureTime",
            c.exposure_time_bounds().ok().map(|(lo, hi)| {
                format!("{:.0} µs ({lo:.0} ..= {hi:.0})", c.exposure_time().unwrap_or(f64::NAN))
            }),
        );
        put(
            "Gain",
            self.has_gain().then(|| {
                let (lo, hi) = c.gain_bounds().unwrap_or((f64::NAN, f64::NAN));
                format!("{} ({lo} ..= {hi})", c.gain().unwrap_or(f64::NAN))
            }),
        );
        put("TriggerSoftware", self.has("TriggerSoftware").then(|| "available".into()));
        put(
            "TriggerSource",
            self.has("TriggerSource").then(|| {
                c.dup_available_trigger_sources()
                    .map(|v| v.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "))
                    .unwrap_or_default()
            }),
        );
        put(
            "AcquisitionFrameRate",
            self.has("AcquisitionFrameRate").then(|| format!("{:.1} Hz", c.frame_rate().unwrap_or(f64::NAN))),
        );
        out
    }

    fn has_gain(&self) -> bool {
        self.has("Gain") || self.has("GainRaw")
    }

    fn require(&self, feature: &str, needed_for: &str) -> Result<(), CameraError> {
        if self.has(feature) {
            Ok(())
        } else {
            Err(CameraError::MissingFeature { feature: feature.into(), needed_for: needed_for.into() })
        }
    }

    /// Sets pixel format, region, gain and trigger, and starts the stream.
    pub fn configure(&mut self, settings: &Settings) -> Result<Configured, CameraError> {
        let result = self.configure_unwatched(settings);
        self.watch(result)
    }

    fn configure_unwatched(&mut self, settings: &Settings) -> Result<Configured, CameraError> {
        self.stop();
        let c = &self.camera;
        // Pixel format: the one asked for, or the best the camera offers.
        let offered: Vec<String> = if self.has("PixelFormat") {
            c.dup_available_pixel_formats_as_strings()
                .map_err(CameraError::aravis("listing pixel formats"))?
                .iter()
                .map(|s| s.to_string())
                .collect()
        } else {
            vec![c.pixel_format_as_string().map(|s| s.to_string()).unwrap_or_default()]
        };
        let format =
            match &settings.pixel_format {
                Some(name) => Format::from_name(name)
                    .filter(|_| offered.iter().any(|o| o == name))
                    .ok_or_else(|| CameraError::UnsupportedPixelFormat {
                        asked: Some(name.clone()),
                        available: offered.clone(),
                    })?,
                None => Format::preference()
                    .into_iter()
                    .find(|f| offered.iter().any(|o| Format::from_name(o) == Some(*f)))
                    .ok_or_else(|| CameraError::UnsupportedPixelFormat {
                        asked: None,
                        available: offered.clone(),
                    })?,
            };
        let name = offered.iter().find(|o| Format::from_name(o) == Some(format)).cloned().unwrap_or_default();
        if self.has("PixelFormat") {
            c.set_pixel_format_from_string(&name)
                .map_err(CameraError::aravis(format!("setting pixel format {name}")))?;
        }
        if let Some([x, y, w, h]) = settings.region {
            self.require("Width", "a region")?;
            let (sw, sh) = c.sensor_size().map_err(CameraError::aravis("reading the sensor size"))?;
            let fits = |o: u32, l: u32, max: i32| l > 0 && u64::from(o) + u64::from(l) <= max.max(0) as u64;
            if !fits(x, w, sw) || !fits(y, h, sh) {
                return Err(CameraError::OutOfRange {
                    setting: format!("region {w}x{h} at ({x}, {y}) on a {sw}x{sh} sensor; width"),
                    value: f64::from(w),
                    min: 1.0,
                    max: f64::from(sw),
                });
            }
            c.set_region(x as i32, y as i32, w as i32, h as i32)
                .map_err(CameraError::aravis("setting the region"))?;
        }
        let gain = match settings.gain {
            Some(g) => {
                if !self.has_gain() {
                    return Err(CameraError::MissingFeature {
                        feature: "Gain".into(),
                        needed_for: "--gain".into(),
                    });
                }
                let (lo, hi) = c.gain_bounds().map_err(CameraError::aravis("reading gain bounds"))?;
                if !(lo..=hi).contains(&g) {
                    return Err(CameraError::OutOfRange {
                        setting: "gain".into(),
                        value: g,
                        min: lo,
                        max: hi,
                    });
                }
                c.set_gain(g).map_err(CameraError::aravis("setting the gain"))?;
                Some(g)
            }
            None => self.has_gain().then(|| c.gain().ok()).flatten(),
        };
        if let Some(rate) = settings.frame_rate_hz {
            self.require("AcquisitionFrameRate", "--frame-rate")?;
            let (lo, hi) = c.frame_rate_bounds().map_err(CameraError::aravis("reading frame-rate bounds"))?;
            if !(lo..=hi).contains(&rate) {
                return Err(CameraError::OutOfRange {
                    setting: "frame rate (Hz)".into(),
                    value: rate,
                    min: lo,
                    max: hi,
                });
            }
            c.set_frame_rate(rate).map_err(CameraError::aravis("setting the frame rate"))?;
        }
        self.require("ExposureTime", "exposure bracketing")
            .or_else(|_| self.require("ExposureTimeAbs", "exposure bracketing"))?;
        let exposure_bounds_us =
            c.exposure_time_bounds().map_err(CameraError::aravis("reading exposure bounds"))?;
        match &settings.trigger {
            Trigger::Software => {
                self.require("TriggerSoftware", "software triggering (or use a hardware trigger line)")?;
                c.set_acquisition_mode(aravis::AcquisitionMode::Continuous)
                    .map_err(CameraError::aravis("setting continuous acquisition"))?;
                c.set_trigger("Software").map_err(CameraError::aravis("selecting the software trigger"))?;
            }
            Trigger::Line(line) => {
                self.require("TriggerSource", "a hardware trigger")?;
                c.set_acquisition_mode(aravis::AcquisitionMode::Continuous)
                    .map_err(CameraError::aravis("setting continuous acquisition"))?;
                c.set_trigger(line).map_err(CameraError::aravis(format!("selecting trigger line {line}")))?;
            }
        }
        let (x, y, w, h) = c.region().map_err(CameraError::aravis("reading the region"))?;
        let region = [x.max(0) as u32, y.max(0) as u32, w.max(0) as u32, h.max(0) as u32];
        self.payload = c.payload().map_err(CameraError::aravis("reading the payload size"))? as usize;
        self.trigger = settings.trigger.clone();
        self.frame_timeout = settings.frame_timeout.max(Duration::from_millis(100));
        let configured = Configured { format, region, exposure_bounds_us, gain };
        self.configured = Some(configured.clone());
        self.start()?;
        Ok(configured)
    }

    fn start(&mut self) -> Result<(), CameraError> {
        let stream = self.camera.create_stream().map_err(CameraError::aravis("creating the stream"))?;
        for _ in 0..4 {
            stream.push_buffer(aravis::Buffer::new_allocate(self.payload));
        }
        self.camera.start_acquisition().map_err(CameraError::aravis("starting acquisition"))?;
        self.stream = Some(stream);
        Ok(())
    }

    /// Stops acquisition (idempotent). A camera that stopped answering is not asked to
    /// (each unanswered command waits out aravis' retries: 7 s on the fake camera).
    pub fn stop(&mut self) {
        if self.stream.take().is_some() && !self.lost {
            let _ = self.camera.stop_acquisition();
        }
        self.unanswered = 0;
    }

    /// Notes a camera that stopped answering (see [`Camera::stop`]).
    fn watch<T>(&mut self, result: Result<T, CameraError>) -> Result<T, CameraError> {
        if matches!(result, Err(CameraError::Lost { .. })) {
            self.lost = true;
        }
        result
    }

    /// One frame at `exposure_us`: sets the exposure, discards frames already queued
    /// (and, after a timeout, the late frames of triggers given up on), triggers
    /// (software trigger) or waits for the line, and decodes the frame.
    pub fn grab(&mut self, exposure_us: f64) -> Result<Frame, CameraError> {
        let result = self.grab_unwatched(exposure_us, false);
        self.watch(result)
    }

    /// [`Camera::grab`] again after it failed, for the same image: a frame of the
    /// trigger given up on that arrives now is that image's, and is taken.
    pub fn grab_again(&mut self, exposure_us: f64) -> Result<Frame, CameraError> {
        let result = self.grab_unwatched(exposure_us, true);
        self.watch(result)
    }

    fn grab_unwatched(&mut self, exposure_us: f64, late_is_ours: bool) -> Result<Frame, CameraError> {
        let configured = self.configured.clone().ok_or_else(|| CameraError::Aravis {
            doing: "grabbing a frame".into(),
            message: "the camera is not configured".into(),
        })?;
        let (lo, hi) = configured.exposure_bounds_us;
        if !(exposure_us.is_finite() && (lo..=hi).contains(&exposure_us)) {
            return Err(CameraError::OutOfRange {
                setting: "exposure (µs)".into(),
                value: exposure_us,
                min: lo,
                max: hi,
            });
        }
        self.camera
            .set_exposure_time(exposure_us)
            .map_err(CameraError::aravis("setting the exposure time"))?;
        let stream = self.stream.as_ref().ok_or_else(|| CameraError::Aravis {
            doing: "grabbing a frame".into(),
            message: "acquisition is stopped".into(),
        })?;
        // Frames queued already: from before this pattern, back to the pool; for
        // `grab_again`, the first is the late frame of this image, taken.
        let mut late_frame = None;
        while let Some(queued) = stream.try_pop_buffer() {
            self.unanswered = self.unanswered.saturating_sub(1);
            if late_is_ours && late_frame.is_none() {
                late_frame = Some(queued);
            } else {
                stream.push_buffer(queued);
            }
        }
        // A frame given up on earlier and still on its way would be read as this
        // pattern's: wait for it (once more the timeout; if it never comes, it is lost)
        // and drop it, unless it is this image's (`grab_again`).
        let wait = self.frame_timeout + Duration::from_micros(exposure_us as u64);
        while self.unanswered > 0 && late_frame.is_none() {
            match stream.timeout_pop_buffer(wait.as_micros() as u64) {
                Some(late) => {
                    self.unanswered -= 1;
                    if late_is_ours {
                        late_frame = Some(late);
                    } else {
                        stream.push_buffer(late);
                    }
                }
                None => self.unanswered = 0,
            }
        }
        let buffer = match late_frame {
            Some(buffer) => buffer,
            None => {
                if self.trigger == Trigger::Software {
                    self.camera
                        .software_trigger()
                        .map_err(CameraError::aravis("sending the software trigger"))?;
                    self.unanswered += 1;
                }
                let start = Instant::now();
                let buffer = stream
                    .timeout_pop_buffer(wait.as_micros() as u64)
                    .ok_or(CameraError::Timeout { waited_ms: start.elapsed().as_millis() as u64 })?;
                if self.trigger == Trigger::Software {
                    self.unanswered -= 1;
                }
                buffer
            }
        };
        let status = buffer.status();
        let frame = if status == aravis::BufferStatus::Success {
            let bytes = ffi::buffer_bytes(&buffer);
            let (w, h) = (buffer.image_width().max(0) as u32, buffer.image_height().max(0) as u32);
            configured.format.decode(&bytes, w, h).ok_or(CameraError::BadFrame {
                status: format!("{} bytes for a {w}x{h} {} image", bytes.len(), configured.format.name()),
            })
        } else {
            Err(CameraError::BadFrame { status: format!("{status:?}") })
        };
        stream.push_buffer(buffer);
        frame
    }
}

impl Drop for Camera {
    fn drop(&mut self) {
        self.stop();
    }
}
