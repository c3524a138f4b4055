//! The device: natively any Vulkan adapter (Mesa's lavapipe without a GPU), in the
//! browser WebGPU.

use std::fmt;

/// Why the GPU renderer could not run.
#[derive(Debug, Clone, PartialEq)]
pub enum GpuError {
    /// No adapter (natively: install a Vulkan driver, e.g. `mesa-vulkan-drivers`).
    NoAdapter(String),
    /// The adapter refused a device.
    Device(String),
    /// Input sizes disagree or exceed the device's limits.
    Input(String),
    /// Reading results back failed.
    Readback(String),
}

impl fmt::Display for GpuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoAdapter(e) => {
                write!(f, "no GPU adapter ({e}); without a GPU install Mesa's lavapipe (mesa-vulkan-drivers)")
            }
            Self::Device(e) => write!(f, "the GPU refused a device: {e}"),
            Self::Input(e) => write!(f, "GPU input: {e}"),
            Self::Readback(e) => write!(f, "reading results from the GPU: {e}"),
        }
    }
}

impl std::error::Error for GpuError {}

/// A device and its queue.
#[derive(Debug)]
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    /// The adapter's name and backend, for reports.
    pub adapter: String,
    /// Set (with wgpu's reason and message) once the device is lost.
    lost: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

impl Gpu {
    /// Any adapter, asynchronously (the browser's way).
    pub async fn new_async() -> Result<Self, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        Self::with_adapter(adapter).await
    }

    /// Why the device was lost (driver reset, the browser reclaiming it, `lose`), once
    /// it has been: nothing drawn after that reaches the screen, so callers report it.
    pub fn lost(&self) -> Option<String> {
        self.lost.lock().ok().and_then(|l| l.clone())
    }

    /// Destroys the device, as a driver reset would (for tests of the lost path).
    pub fn lose(&self) {
        self.device.destroy();
        // Native backends report the loss on the next poll.
        let _ = self.device.poll(wgpu::PollType::Poll);
    }

    pub(crate) async fn with_adapter(adapter: wgpu::Adapter) -> Result<Self, GpuError> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let required_limits = wgpu::Limits {
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
            ..wgpu::Limits::default()
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("dipolar"),
                required_features: wgpu::Features::empty(),
                required_limits,
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::Device(e.to_string()))?;
        let lost = std::sync::Arc::new(std::sync::Mutex::new(None));
        let flag = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = flag.lock() {
                *l = Some(format!("{reason:?}: {message}"));
            }
        });
        Ok(Self { device, queue, adapter: format!("{} ({:?})", info.name, info.backend), lost })
    }

    /// An adapter and device that can present to `canvas`, the canvas's surface and its
    /// preferred format (the browser's way; configure it with [`Gpu::configure`]).
    #[cfg(target_arch = "wasm32")]
    pub async fn for_canvas(
        canvas: web_sys::HtmlCanvasElement,
    ) -> Result<(Self, wgpu::Surface<'static>, wgpu::TextureFormat), GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
        let surface = instance
            .create_surface(wgpu::SurfaceTarget::Canvas(canvas))
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: Some(&surface),
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let preferred = surface.get_capabilities(&adapter).formats.first().copied();
        let gpu = Self::with_adapter(adapter).await?;
        Ok((gpu, surface, preferred.unwrap_or(wgpu::TextureFormat::Bgra8Unorm)))
    }

    /// Configures `surface` in `format` at `width x height`; returns the sRGB format
    /// views should use (the shaders write linear light).
    pub fn configure(
        &self,
        surface: &wgpu::Surface<'_>,
        format: wgpu::TextureFormat,
        width: u32,
        height: u32,
    ) -> wgpu::TextureFormat {
        let format = format.remove_srgb_suffix();
        let srgb = format.add_srgb_suffix();
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        self.configure_vsync(surface, format, (width, height), usage, vec![srgb]);
        srgb
    }

    /// Configures `surface` for vsync-locked presentation (`Fifo`, at most one frame
    /// queued), opaque: the one configuration every surface of the project uses.
    pub(crate) fn configure_vsync(
        &self,
        surface: &wgpu::Surface<'_>,
        format: wgpu::TextureFormat,
        (width, height): (u32, u32),
        usage: wgpu::TextureUsages,
        view_formats: Vec<wgpu::TextureFormat>,
    ) {
        surface.configure(
            &self.device,
            &wgpu::SurfaceConfiguration {
                usage,
                format,
                width: width.max(1),
                height: height.max(1),
                present_mode: wgpu::PresentMode::Fifo,
                desired_maximum_frame_latency: 1,
                alpha_mode: wgpu::CompositeAlphaMode::Opaque,
                color_space: wgpu::SurfaceColorSpace::Auto,
                view_formats,
            },
        );
    }

    /// Sets `flag` once the GPU has finished everything submitted so far (for frame
    /// times that include the GPU's work, not just its submission).
    pub fn flag_when_done(&self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) {
        self.queue.on_submitted_work_done(move || flag.store(true, std::sync::atomic::Ordering::Release));
    }

    /// Shows a drawn surface texture.
    pub fn present(&self, texture: wgpu::SurfaceTexture) {
        self.queue.present(texture);
    }

    /// Any adapter, blocking (native).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn new() -> Result<Self, GpuError> {
        pollster::block_on(Self::new_async())
    }
}
