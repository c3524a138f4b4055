//! The camera layer through the real GigE Vision stack: aravis' fake camera on
//! 127.0.0.1, its frames rendered by the test. One test function: port 3956 is shared.

use dipolar_camera::pixels::Format;
use dipolar_camera::{Camera, CameraError, FakeGvCamera, Settings, Trigger};
use std::time::Duration;

#[test]
fn frames_rendered_by_the_fake_camera_arrive_exposure_scaled_and_intact() {
    // Port 3956 is shared with every other fake camera on this machine.
    let _port = dipolar_camera::PortLock::acquire().expect("the fake camera's port lock");
    // Each frame: pixel i reads (i mod 100) / 100 of full scale per ms of exposure.
    let fake = FakeGvCamera::start("DIPOLAR1", |r| {
        let Some(format) = r.format else { return };
        let n = (r.width * r.height * format.channels()) as usize;
        let ms = r.exposure_us as f32 / 1000.0;
        let readings: Vec<f32> = (0..n).map(|i| (i % 100) as f32 / 100.0 * ms).collect();
        format.encode(&readings, r.data);
    })
    .unwrap();
    let mut camera = Camera::open(Some(fake.address())).unwrap();
    let features = camera.features();
    assert!(features.iter().any(|(n, v)| n == "PixelFormat" && v.contains("Mono16")), "{features:?}");
    let settings = Settings {
        region: Some([0, 0, 64, 48]),
        frame_timeout: Duration::from_millis(1500),
        ..Settings::default()
    };
    let configured = camera.configure(&settings).unwrap();
    assert_eq!(configured.format, Format::Mono16, "16-bit preferred");
    assert_eq!(configured.region, [0, 0, 64, 48]);
    for exposure_us in [1000.0, 500.0] {
        let frame = camera.grab(exposure_us).unwrap();
        assert_eq!((frame.width, frame.height, frame.channels, frame.bits), (64, 48, 1, 16));
        let ms = (exposure_us / 1000.0) as f32;
        for (i, v) in frame.data.iter().enumerate() {
            let want = (i % 100) as f32 / 100.0 * ms;
            assert!((v - want).abs() <= 1.0 / 65535.0, "pixel {i}: {v} vs {want}");
        }
    }
    // What the camera cannot do is an error, not a panic.
    let bad = Settings { pixel_format: Some("BayerRG16".into()), ..settings.clone() };
    assert!(matches!(camera.configure(&bad), Err(CameraError::UnsupportedPixelFormat { .. })));
    let line = Settings { trigger: Trigger::Line("Line7".into()), ..settings.clone() };
    let err = camera.configure(&line).err();
    assert!(err.is_some(), "no Line7 on the fake camera");
    camera.configure(&settings).unwrap();
    let out_of_range = camera.grab(1e12).unwrap_err();
    assert!(out_of_range.to_string().contains("outside the camera's range"), "{out_of_range}");
    assert!(camera.grab(f64::NAN).is_err());
    drop(camera);
    drop(fake);
    a_frame_given_up_on_is_not_read_as_the_next_one();

    // Unplugged: the next grab times out with a message, never hangs.
    let mut fake = FakeGvCamera::start("DIPOLAR1", |_| {}).unwrap();
    let mut camera = Camera::open(Some(fake.address())).unwrap();
    camera.configure(&settings).unwrap();
    fake.stop();
    let gone = camera.grab(1000.0).unwrap_err();
    assert!(matches!(gone, CameraError::Timeout { .. } | CameraError::Lost { .. }), "{gone}");
    assert!(gone.to_string().contains("camera"), "{gone}");
    assert!(Camera::open(Some("no-such-camera-9")).is_err());
}

/// A frame that comes after its grab timed out (the capture then asks again) is thrown
/// away by the next grab, which reads the pattern shown now, not the one before.
fn a_frame_given_up_on_is_not_read_as_the_next_one() {
    use std::sync::{Arc, Mutex};
    // (what every pixel reads, whether the camera takes 500 ms to render it)
    let shown = Arc::new(Mutex::new((0.25f32, true)));
    let seen = shown.clone();
    let _fake = FakeGvCamera::start("DIPOLAR1", move |r| {
        let Some(format) = r.format else { return };
        let (value, slow) = *seen.lock().unwrap();
        if slow {
            std::thread::sleep(Duration::from_millis(500));
        }
        let n = (r.width * r.height * format.channels()) as usize;
        format.encode(&vec![value; n], r.data);
    })
    .unwrap();
    let mut camera = Camera::open(Some("127.0.0.1")).unwrap();
    let settings = Settings {
        region: Some([0, 0, 64, 48]),
        frame_timeout: Duration::from_millis(400),
        ..Settings::default()
    };
    camera.configure(&settings).unwrap();
    let late = camera.grab(1000.0).unwrap_err();
    assert!(matches!(late, CameraError::Timeout { .. }), "{late}");
    // The projector moves on while that frame is still on its way.
    *shown.lock().unwrap() = (0.75, false);
    let frame = camera.grab(1000.0).unwrap();
    assert!(
        frame.data.iter().all(|&v| (v - 0.75).abs() < 1e-3),
        "read {} (the late frame's 0.25?)",
        frame.data[0]
    );
}
