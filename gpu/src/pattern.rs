//! The projector window's content: a pattern image, pixel for pixel, in white or one
//! primary, presented vsync-locked (`Fifo`, at most one frame queued) so that
//! [`PatternScreen::show`] returns only once the pattern has reached the screen.

use crate::{Gpu, GpuError};
use wgpu::util::DeviceExt;

/// A window surface that shows patterns.
pub struct PatternScreen {
    surface: wgpu::Surface<'static>,
    format: wgpu::TextureFormat,
    pipeline: wgpu::RenderPipeline,
    width: u32,
    height: u32,
}

impl Gpu {
    /// An adapter and device that can present to `window`, and the window's surface
    /// (native).
    pub fn for_window(
        window: impl Into<wgpu::SurfaceTarget<'static>>,
    ) -> Result<(Gpu, wgpu::Surface<'static>), GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let surface = instance.create_surface(window).map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: Some(&surface),
            ..Default::default()
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let gpu = pollster::block_on(Gpu::with_adapter(adapter))?;
        Ok((gpu, surface))
    }
}

impl PatternScreen {
    /// Configures `surface` at `width x height` (the projector's resolution) for
    /// vsync-locked presentation.
    pub fn new(
        gpu: &Gpu,
        surface: wgpu::Surface<'static>,
        width: u32,
        height: u32,
    ) -> Result<Self, GpuError> {
        let format = wgpu::TextureFormat::Bgra8Unorm;
        gpu.configure_vsync(
            &surface,
            format,
            (width, height),
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            vec![],
        );
        let module = gpu.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pattern"),
            source: wgpu::ShaderSource::Wgsl(crate::shaders::PATTERN.into()),
        });
        let pipeline = gpu.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("pattern"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(format.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        Ok(Self { surface, format, pipeline, width, height })
    }

    /// Shows `lit` (one byte per projector pixel, row-major, 0 dark and 255 lit) in
    /// `tint` (`[1, 1, 1]` white, `[1, 0, 0]` the red primary...), and returns once it
    /// is on screen: the frame is presented, then the next one is acquired, which under
    /// `Fifo` with one frame queued waits for the pattern's vertical blank.
    pub fn show(&self, gpu: &Gpu, lit: &[u8], tint: [f32; 3]) -> Result<(), GpuError> {
        let (w, h) = (self.width, self.height);
        if lit.len() != w as usize * h as usize {
            return Err(GpuError::Input(format!("a pattern of {} bytes for a {w}x{h} projector", lit.len())));
        }
        let device = &gpu.device;
        let texture = device.create_texture_with_data(
            &gpu.queue,
            &wgpu::TextureDescriptor {
                label: Some("pattern"),
                size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::R8Unorm,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            lit,
        );
        let tint = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("tint"),
            contents: bytemuck::cast_slice(&[tint[0], tint[1], tint[2], 1.0f32]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let view = texture.create_view(&Default::default());
        let bind = crate::layout::group(
            device,
            "pattern",
            &self.pipeline.get_bind_group_layout(0),
            &[wgpu::BindingResource::TextureView(&view), tint.as_entire_binding()],
        );
        // Twice: the second acquire returns only after the first frame was shown.
        for _ in 0..2 {
            let frame = match self.surface.get_current_texture() {
                wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
                other => {
                    return Err(GpuError::Device(format!("the projector window has no frame ({other:?})")));
                }
            };
            let target = frame.texture.create_view(&wgpu::TextureViewDescriptor {
                format: Some(self.format),
                ..Default::default()
            });
            let mut encoder = device.create_command_encoder(&Default::default());
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("pattern"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &target,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.draw(0..3, 0..1);
            }
            gpu.queue.submit([encoder.finish()]);
            gpu.present(frame);
        }
        let _ = device.poll(wgpu::PollType::wait_indefinitely());
        Ok(())
    }
}
