//! aravis' GigE Vision fake camera, in-process on 127.0.0.1, with frames from a
//! callback: the test rig for capture (a simulated scene seen through the real GigE
//! Vision stack) and a camera for demonstrations without hardware.

use crate::CameraError;
use crate::ffi;
use crate::pixels::Format;

/// One frame the fake camera is about to send.
pub struct FillRequest<'a> {
    /// The frame's bytes (fill `width * height * bytes_per_pixel`).
    pub data: &'a mut [u8],
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The exposure the camera is set to, µs.
    pub exposure_us: u32,
    /// The gain the camera is set to (raw register value).
    pub gain: u32,
    /// The pixel format the camera is set to (`None`: one Dipolar does not read).
    pub format: Option<Format>,
}

/// What renders each frame.
pub type FillFn = Box<dyn Fn(FillRequest<'_>) + Send + Sync>;

/// Exclusive use of the fake camera's port (3956 on 127.0.0.1) by this thread, against
/// every other thread and process that asks for it (an advisory lock on a file in the
/// temporary directory, released when dropped). Tests that start fake cameras, in
/// process or as `arv-fake-gv-camera-0.8`, hold it for their whole run: test binaries
/// run side by side (`cargo xtask test`), and two fake cameras on one port answer in
/// turn.
#[derive(Debug)]
pub struct PortLock {
    _file: std::fs::File,
}

impl PortLock {
    /// Waits until no one else holds the port, then holds it.
    pub fn acquire() -> std::io::Result<Self> {
        let path = std::env::temp_dir().join("dipolar-gige-fake-camera-port-3956.lock");
        let file = std::fs::File::options().create(true).truncate(false).write(true).open(path)?;
        file.lock()?;
        Ok(Self { _file: file })
    }
}

/// How often the fake camera looks for a software trigger, Hz.
const TRIGGER_TICK_HZ: f64 = 1000.0;

/// A fake GigE Vision camera listening on 127.0.0.1 (port 3956, so one at a time per
/// machine: hold a [`PortLock`]). Open it with [`crate::Camera::open`]`(Some("127.0.0.1"))`.
pub struct FakeGvCamera {
    // Field order matters: the camera (and its threads) goes before the callback.
    camera: Option<aravis::GvFakeCamera>,
    /// Read only by aravis' threads, through the pointer `ffi::set_fill_pattern` gave them.
    _fill: Box<FillFn>,
}

impl FakeGvCamera {
    /// Starts a fake camera with serial number `serial` whose frames `fill` renders.
    pub fn start(
        serial: &str,
        fill: impl Fn(FillRequest<'_>) + Send + Sync + 'static,
    ) -> Result<Self, CameraError> {
        let camera = aravis::GvFakeCamera::new(Some("127.0.0.1"), Some(serial));
        if !camera.is_running() {
            return Err(CameraError::Aravis {
                doing: "starting the GigE Vision fake camera on 127.0.0.1".into(),
                message: "it is not listening (is port 3956 taken by another fake camera?)".into(),
            });
        }
        // aravis' fake camera looks for a software trigger only once per tick of its
        // "trigger frequency", 25 Hz unless set: 20 ms on average before each triggered
        // frame, most of a capture's time. A real camera answers within its exposure and
        // read-out; ticking at 1 kHz keeps the fake's answer under a millisecond.
        if let Some(fake) = camera.fake_camera() {
            fake.set_trigger_frequency(TRIGGER_TICK_HZ);
        }
        let fill: Box<FillFn> = Box::new(Box::new(fill));
        ffi::set_fill_pattern(&camera, &fill);
        // Two fake cameras can both bind 127.0.0.1:3956, and then either answers: make
        // sure the one that answers is this one.
        let here: Vec<String> =
            crate::devices().into_iter().filter(|d| d.address == "127.0.0.1").map(|d| d.id).collect();
        if here.len() != 1 || !here[0].ends_with(serial) {
            return Err(CameraError::Aravis {
                doing: format!("starting the GigE Vision fake camera {serial} on 127.0.0.1"),
                message: format!(
                    "other cameras answer there ({}): stop them (an `arv-fake-gv-camera-0.8` process?)",
                    here.join(", ")
                ),
            });
        }
        Ok(Self { camera: Some(camera), _fill: fill })
    }

    /// The address to open it by.
    pub fn address(&self) -> &'static str {
        "127.0.0.1"
    }

    /// Stops the camera now (as if unplugged): later grabs time out.
    pub fn stop(&mut self) {
        self.camera = None;
    }
}

impl Drop for FakeGvCamera {
    fn drop(&mut self) {
        // The camera's threads call the fill function: stop them before it is dropped.
        self.camera = None;
    }
}
