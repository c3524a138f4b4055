//! The few calls into aravis' C API that its Rust binding leaves unsafe: the device
//! list, a buffer's bytes, and the fake camera's fill callback. Every block states why
//! it is sound.
#![expect(
    unsafe_code,
    reason = "the FFI to libaravis the safe crate lacks: each block has its SAFETY argument"
)]

use crate::DeviceInfo;
use crate::fake::{FillFn, FillRequest};
use crate::pixels::{Cfa, Format};
use glib::translate::ToGlibPtr;
use std::ffi::c_void;
use std::sync::Mutex;

/// Serialises aravis' global device list.
static DEVICE_LIST: Mutex<()> = Mutex::new(());

/// Every GenICam device aravis finds now (GigE Vision discovery takes about a second).
pub fn device_list() -> Vec<DeviceInfo> {
    let _guard = DEVICE_LIST.lock().unwrap_or_else(|p| p.into_inner());
    // SAFETY: aravis' device list is global state; the mutex above makes this the only
    // thread touching it through this crate, which is the only user in Dipolar.
    let devices = unsafe { aravis::get_device_list() };
    let text = |s: &std::ffi::CStr| s.to_string_lossy().into_owned();
    devices
        .iter()
        .map(|d| DeviceInfo {
            id: text(&d.id),
            vendor: text(&d.vendor),
            model: text(&d.model),
            address: text(&d.address),
            protocol: text(&d.protocol),
            physical_id: text(&d.physical_id),
        })
        .collect()
}

/// A copy of the buffer's bytes.
pub fn buffer_bytes(buffer: &aravis::Buffer) -> Vec<u8> {
    let (data, len) = buffer.data();
    if data.is_null() {
        return Vec::new();
    }
    // SAFETY: aravis returns the buffer's own allocation and its size; `buffer` holds a
    // reference, so the memory stays valid while we copy it out.
    unsafe { std::slice::from_raw_parts(data, len) }.to_vec()
}

/// Installs `fill` as the fake camera's fill-pattern callback. `fill` must outlive the
/// camera's use of it: [`crate::FakeGvCamera`] owns both and drops the camera first.
pub fn set_fill_pattern(camera: &aravis::GvFakeCamera, fill: &FillFn) {
    let Some(fake) = camera.fake_camera() else { return };
    let data = fill as *const FillFn as *mut c_void;
    // SAFETY: `fake` is a live ArvFakeCamera; `data` points at a `FillFn` that its owner
    // keeps alive (and unmoved, boxed) until the camera is gone; the trampoline only
    // reads it.
    unsafe {
        aravis_sys::arv_fake_camera_set_fill_pattern(fake.to_glib_none().0, Some(trampoline), data);
    }
}

unsafe extern "C" fn trampoline(
    buffer: *mut aravis_sys::ArvBuffer,
    data: *mut c_void,
    exposure_us: u32,
    gain: u32,
    pixel_format: aravis_sys::ArvPixelFormat,
) {
    if buffer.is_null() || data.is_null() {
        return;
    }
    let format = Format::preference().into_iter().find(|f| format_raw(*f) == pixel_format);
    // SAFETY: `data` is the `FillFn` installed by `set_fill_pattern`, alive while the
    // camera runs; `buffer` is the buffer aravis is filling. aravis reports no size
    // before the frame is complete, but it calls this only after checking that the
    // buffer's allocation holds the payload of the camera's width, height and pixel
    // format (otherwise the frame is marked SIZE_MISMATCH and this is not called), so
    // `width * height * bytes_per_pixel` bytes from the data pointer are the buffer's
    // own; nothing else touches them during the callback (aravis holds its fill mutex).
    let (fill, bytes, width, height) = unsafe {
        let fill = &*(data as *const FillFn);
        let width = aravis_sys::arv_buffer_get_image_width(buffer).max(0) as u32;
        let height = aravis_sys::arv_buffer_get_image_height(buffer).max(0) as u32;
        let len = format.map_or(0, |f| width as usize * height as usize * f.bytes_per_pixel());
        let ptr = aravis_sys::arv_buffer_get_data(buffer, std::ptr::null_mut());
        if ptr.is_null() {
            return;
        }
        (fill, std::slice::from_raw_parts_mut(ptr, len), width, height)
    };
    let request = FillRequest { data: bytes, width, height, exposure_us, gain, format };
    // A panic must not unwind into C: the frame is then left as it was.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| fill(request)));
}

/// aravis' code of a pixel format.
pub fn format_raw(format: Format) -> u32 {
    use aravis::PixelFormat as P;
    match format {
        Format::Mono8 => P::MONO_8,
        Format::Mono10 => P::MONO_10,
        Format::Mono12 => P::MONO_12,
        Format::Mono16 => P::MONO_16,
        Format::Rgb8 => P::RGB_8_PACKED,
        Format::Bayer(cfa, bits) => {
            let [b8, b10, b12, b16] = match cfa {
                Cfa::Rg => [P::BAYER_RG_8, P::BAYER_RG_10, P::BAYER_RG_12, P::BAYER_RG_16],
                Cfa::Gr => [P::BAYER_GR_8, P::BAYER_GR_10, P::BAYER_GR_12, P::BAYER_GR_16],
                Cfa::Gb => [P::BAYER_GB_8, P::BAYER_GB_10, P::BAYER_GB_12, P::BAYER_GB_16],
                Cfa::Bg => [P::BAYER_BG_8, P::BAYER_BG_10, P::BAYER_BG_12, P::BAYER_BG_16],
            };
            match bits {
                8 => b8,
                10 => b10,
                12 => b12,
                _ => b16,
            }
        }
    }
    .raw()
}
