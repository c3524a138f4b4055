//! A face resident on the GPU: its static data is uploaded once ([`Gpu::renderer`]);
//! [`Renderer::relight`] recomputes only what a change of lights calls for (shadow maps
//! when the rig has shadows, irradiance, then the diffusion or local reflection), and
//! [`Renderer::draw`] shades the mesh from a view into any target (an offscreen texture,
//! or the browser's canvas), which a camera move alone needs.

use crate::layout::{Slot, group, layout};
use crate::pack::{GpuBlur, GpuParams, GpuPinhole, GpuProjector, GpuSpot, GpuView};
use crate::passes::{
    NEAR_FAR_MM, POSITION, UV, begin, compute_pipeline, depth_texture, layer_view, render_pipeline, scaled,
    shadow_maps, spot_pinhole, uniform, uniform_group,
};
use crate::{Face, Gpu, GpuError, Lights, MAX_LIGHTS, Pattern, Pinhole, Settings, Work};
use wgpu::util::DeviceExt;

const STORAGE: wgpu::BufferUsages =
    wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_SRC).union(wgpu::BufferUsages::COPY_DST);

/// The face's buffers, pipelines and bind groups.
#[derive(Debug)]
pub struct Renderer {
    texels: Pinhole,
    settings: Settings,
    groups: (u32, u32),
    index_count: u32,
    positions: wgpu::Buffer,
    uvs: wgpu::Buffer,
    indices: wgpu::Buffer,
    depth: wgpu::Buffer,
    normals: wgpu::Buffer,
    params: wgpu::Buffer,
    projectors: wgpu::Buffer,
    spots: wgpu::Buffer,
    pattern_pixels: wgpu::Buffer,
    pub(crate) irradiance: wgpu::Buffer,
    stretch: wgpu::Buffer,
    pub(crate) exitance: wgpu::Buffer,
    maps: wgpu::Texture,
    maps_layers: u32,
    irradiance_layout: wgpu::BindGroupLayout,
    irradiance_pipeline: wgpu::ComputePipeline,
    irradiance_group: Option<wgpu::BindGroup>,
    blur_pipeline: wgpu::ComputePipeline,
    local_pipeline: wgpu::ComputePipeline,
    /// Per Gaussian: the u pass and the v pass.
    blur_groups: Vec<[wgpu::BindGroup; 2]>,
    local_group: wgpu::BindGroup,
    shadow_bind: wgpu::BindGroupLayout,
    shadow_pipeline: wgpu::RenderPipeline,
    view_bind: wgpu::BindGroupLayout,
    view_uniform: wgpu::Buffer,
    view_group: wgpu::BindGroup,
    /// Per texel: a colour (linear RGB) and its opacity over the shaded face.
    overlay: wgpu::Buffer,
    overlay_on: bool,
    view_pipelines: Vec<(wgpu::TextureFormat, wgpu::RenderPipeline)>,
    view_depth: Option<((u32, u32), wgpu::TextureView)>,
}

impl Gpu {
    /// Uploads `face` and builds every pipeline; nothing is lit until [`Renderer::relight`].
    pub fn renderer(&self, face: &Face, settings: &Settings) -> Result<Renderer, GpuError> {
        crate::render::check_face(face)?;
        let device = &self.device;
        let (w, h) = (face.texels.width, face.texels.height);
        let texels = (w * h) as usize;
        let n = face.variances_mm2.len();
        let init = |label: &str, contents: &[u8], usage| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage,
            })
        };
        let zeros = |label: &str, bytes: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16) as u64,
                usage: STORAGE,
                mapped_at_creation: false,
            })
        };
        let read = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let normals: Vec<[f32; 4]> = face.normals.iter().map(|n| [n[0], n[1], n[2], 0.0]).collect();
        let (irradiance, stretch) = (zeros("irradiance", texels * 16), zeros("stretch", texels * 16));
        let (a, b, exitance) =
            (zeros("blur a", texels * 16), zeros("blur b", texels * 16), zeros("exitance", texels * 16));
        let weights = init("weights", bytemuck::cast_slice(face.weights), read);
        let compute = wgpu::ShaderStages::COMPUTE;
        use Slot::{Maps, Read, ReadWrite, Uniform};
        let irradiance_layout = layout(
            device,
            "irradiance",
            compute,
            &[Uniform, Read, Read, Read, Read, Read, Maps, ReadWrite, ReadWrite],
        );
        let diffusion_layout =
            layout(device, "diffusion", compute, &[Uniform, Read, Read, ReadWrite, Read, ReadWrite]);
        let blur = |axis: u32, j: u32, sigma_mm: f32, accumulate: bool| GpuBlur {
            size: [w, h, axis, j],
            sigma: [sigma_mm, settings.max_taps.max(3) as f32, n as f32, if accumulate { 1.0 } else { 0.0 }],
        };
        let diffusion_group = |uniform_value: GpuBlur, src: &wgpu::Buffer, dst: &wgpu::Buffer| {
            let u = uniform(device, "blur", &uniform_value);
            group(
                device,
                "diffusion",
                &diffusion_layout,
                &[
                    u.as_entire_binding(),
                    src.as_entire_binding(),
                    stretch.as_entire_binding(),
                    dst.as_entire_binding(),
                    weights.as_entire_binding(),
                    exitance.as_entire_binding(),
                ],
            )
        };
        // Each Gaussian blurs the irradiance itself (not the previous Gaussian's result):
        // the texel-integrated weights then count the texel box once.
        let blur_groups = face
            .variances_mm2
            .iter()
            .enumerate()
            .map(|(j, &v)| {
                let sigma = v.max(0.0).sqrt();
                [
                    diffusion_group(blur(0, j as u32, sigma, false), &irradiance, &a),
                    diffusion_group(blur(1, j as u32, sigma, true), &a, &b),
                ]
            })
            .collect();
        let local_group = diffusion_group(blur(0, 0, 0.0, false), &irradiance, &a);
        let shadow_bind = layout(device, "shadow", wgpu::ShaderStages::VERTEX, &[Uniform]);
        let view_bind =
            layout(device, "view", wgpu::ShaderStages::VERTEX_FRAGMENT, &[Uniform, Read, Read, Read]);
        let view_uniform = uniform(device, "view", &GpuView::zeroed());
        let overlay = zeros("overlay", 16);
        let view_group = view_group(device, &view_bind, &view_uniform, &exitance, &stretch, &overlay);
        let mut encoder = device.create_command_encoder(&Default::default());
        let maps = shadow_maps(device, &mut encoder, 0, 1);
        self.queue.submit([encoder.finish()]);
        Ok(Renderer {
            texels: face.texels,
            settings: *settings,
            groups: (w.div_ceil(8), h.div_ceil(8)),
            index_count: face.indices.len() as u32,
            positions: init("positions", bytemuck::cast_slice(face.positions_mm), wgpu::BufferUsages::VERTEX),
            uvs: init("uvs", bytemuck::cast_slice(face.uvs), wgpu::BufferUsages::VERTEX),
            indices: init("indices", bytemuck::cast_slice(face.indices), wgpu::BufferUsages::INDEX),
            depth: init("depth", bytemuck::cast_slice(face.depth_mm), read),
            normals: init("normals", bytemuck::cast_slice(&normals), read),
            params: uniform(device, "params", &GpuParams::zeroed()),
            projectors: zeros("projectors", MAX_LIGHTS * size_of::<GpuProjector>()),
            spots: zeros("spots", MAX_LIGHTS * size_of::<GpuSpot>()),
            pattern_pixels: zeros("pattern pixels", 16),
            irradiance,
            stretch,
            exitance,
            maps,
            maps_layers: 0,
            irradiance_pipeline: compute_pipeline(
                device,
                "irradiance",
                crate::shaders::IRRADIANCE,
                "main",
                &irradiance_layout,
            ),
            irradiance_layout,
            irradiance_group: None,
            blur_pipeline: compute_pipeline(
                device,
                "blur",
                crate::shaders::DIFFUSION,
                "blur_pass",
                &diffusion_layout,
            ),
            local_pipeline: compute_pipeline(
                device,
                "local reflection",
                crate::shaders::DIFFUSION,
                "local_reflection",
                &diffusion_layout,
            ),
            blur_groups,
            local_group,
            shadow_pipeline: render_pipeline(
                device,
                "shadow",
                crate::shaders::SHADOW,
                &shadow_bind,
                &[Some(POSITION)],
                crate::passes::MAP_FORMAT,
            ),
            shadow_bind,
            view_bind,
            view_uniform,
            view_group,
            overlay,
            overlay_on: false,
            view_pipelines: Vec::new(),
            view_depth: None,
        })
    }
}

impl Renderer {
    /// The texel grid.
    pub fn texels(&self) -> Pinhole {
        self.texels
    }

    /// Lights the face: shadow maps (with `shadows`), irradiance, then the diffusion
    /// (with `subsurface`) or local reflection, into the texture-space exitance.
    pub fn relight(&mut self, gpu: &Gpu, lights: &Lights) -> Result<Work, GpuError> {
        crate::render::check_lights(lights)?;
        let device = &gpu.device;
        let mut work = Work { texels: self.texels.width * self.texels.height, ..Work::default() };
        let mut encoder = device.create_command_encoder(&Default::default());
        // Shadow maps: one layer per light, only when the rig asks for shadows.
        let size = self.settings.shadow_map_px.clamp(16, 8192);
        let shadow_pinholes: Vec<Pinhole> = lights
            .projectors
            .iter()
            .map(|p| scaled(&p.pinhole, size))
            .chain(lights.spotlights.iter().map(|s| spot_pinhole(s, size)))
            .collect();
        let layers = if lights.shadows { shadow_pinholes.len() as u32 } else { 0 };
        if layers != self.maps_layers {
            self.maps = shadow_maps(device, &mut encoder, layers, size);
            self.maps_layers = layers;
            self.irradiance_group = None;
        }
        if layers > 0 {
            let depth = depth_texture(device, size, size);
            for (layer, pinhole) in shadow_pinholes.iter().enumerate() {
                let u = uniform(
                    device,
                    "shadow pinhole",
                    &GpuPinhole::new(pinhole, NEAR_FAR_MM.0, NEAR_FAR_MM.1),
                );
                let g = uniform_group(device, &self.shadow_bind, &u);
                let target = layer_view(&self.maps, layer as u32);
                let mut pass = begin(&mut encoder, &target, Some(&depth), 1e30);
                // The map may be wider than tall: its pinhole's image is the top-left part.
                pass.set_viewport(0.0, 0.0, pinhole.width as f32, pinhole.height as f32, 0.0, 1.0);
                pass.set_pipeline(&self.shadow_pipeline);
                pass.set_bind_group(0, &g, &[]);
                pass.set_vertex_buffer(0, self.positions.slice(..));
                pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..self.index_count, 0, 0..1);
            }
            work.shadow_passes = layers;
        }
        // The lights' uniforms.
        let mut pixels: Vec<[f32; 4]> = Vec::new();
        let projectors: Vec<GpuProjector> = lights
            .projectors
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let offset = pixels.len() as u32;
                if let Pattern::Image(image) = &p.pattern {
                    pixels.extend(image.iter().map(|c| [c[0], c[1], c[2], 0.0]));
                }
                let shadow = GpuPinhole::new(&shadow_pinholes[i], NEAR_FAR_MM.0, NEAR_FAR_MM.1);
                GpuProjector::new(p, shadow, offset, lights.shadows.then_some(i as u32))
            })
            .collect();
        let spots: Vec<GpuSpot> = lights
            .spotlights
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let k = lights.projectors.len() + i;
                let shadow = GpuPinhole::new(&shadow_pinholes[k], NEAR_FAR_MM.0, NEAR_FAR_MM.1);
                GpuSpot::new(s, shadow, lights.shadows.then_some(k as u32))
            })
            .collect();
        pixels.push([0.0; 4]);
        if (pixels.len() * 16) as u64 > self.pattern_pixels.size() {
            self.pattern_pixels = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("pattern pixels"),
                size: (pixels.len() * 16) as u64,
                usage: STORAGE,
                mapped_at_creation: false,
            });
            self.irradiance_group = None;
        }
        let queue = &gpu.queue;
        queue.write_buffer(&self.pattern_pixels, 0, bytemuck::cast_slice(&pixels));
        queue.write_buffer(&self.projectors, 0, bytemuck::cast_slice(&projectors));
        queue.write_buffer(&self.spots, 0, bytemuck::cast_slice(&spots));
        let params = GpuParams {
            camera: GpuPinhole::new(&self.texels, NEAR_FAR_MM.0, NEAR_FAR_MM.1),
            ambient: [lights.ambient[0], lights.ambient[1], lights.ambient[2], 0.0],
            counts: [projectors.len() as u32, spots.len() as u32, 0, 0],
        };
        queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        let irradiance_group = self.irradiance_group.get_or_insert_with(|| {
            let maps = self.maps.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2Array),
                ..Default::default()
            });
            group(
                device,
                "irradiance",
                &self.irradiance_layout,
                &[
                    self.params.as_entire_binding(),
                    self.projectors.as_entire_binding(),
                    self.spots.as_entire_binding(),
                    self.depth.as_entire_binding(),
                    self.normals.as_entire_binding(),
                    self.pattern_pixels.as_entire_binding(),
                    wgpu::BindingResource::TextureView(&maps),
                    self.irradiance.as_entire_binding(),
                    self.stretch.as_entire_binding(),
                ],
            )
        });
        encoder.clear_buffer(&self.exitance, 0, None);
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.irradiance_pipeline);
            pass.set_bind_group(0, &*irradiance_group, &[]);
            pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
            if lights.subsurface {
                pass.set_pipeline(&self.blur_pipeline);
                for g in self.blur_groups.iter().flatten() {
                    pass.set_bind_group(0, g, &[]);
                    pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
                    work.blur_passes += 1;
                }
            } else {
                pass.set_pipeline(&self.local_pipeline);
                pass.set_bind_group(0, &self.local_group, &[]);
                pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
                work.local_passes += 1;
            }
        }
        queue.submit([encoder.finish()]);
        Ok(work)
    }

    /// Sets (or with `None` removes) the overlay drawn over the face: per texel a linear
    /// RGB colour and its opacity (0 leaves the shaded face, 1 replaces it), nearest
    /// texel. A camera move keeps it; nothing is relit.
    pub fn set_overlay(&mut self, gpu: &Gpu, texels: Option<&[[f32; 4]]>) -> Result<(), GpuError> {
        let n = (self.texels.width * self.texels.height) as usize;
        match texels {
            None => self.overlay_on = false,
            Some(t) if t.len() != n => {
                return Err(GpuError::Input(format!("an overlay of {} texels for a face of {n}", t.len())));
            }
            Some(t) => {
                let bytes = (n * 16).max(16) as u64;
                if self.overlay.size() != bytes {
                    self.overlay = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("overlay"),
                        size: bytes,
                        usage: STORAGE,
                        mapped_at_creation: false,
                    });
                    self.view_group = view_group(
                        &gpu.device,
                        &self.view_bind,
                        &self.view_uniform,
                        &self.exitance,
                        &self.stretch,
                        &self.overlay,
                    );
                }
                gpu.queue.write_buffer(&self.overlay, 0, bytemuck::cast_slice(t));
                self.overlay_on = true;
            }
        }
        Ok(())
    }

    /// Shades the mesh seen from `view` into `target` (format `format`, `view`'s size):
    /// the texture-space exitance times `colour_matrix` (rows; fold an exposure into it),
    /// under the overlay if one is set.
    pub fn draw(
        &mut self,
        gpu: &Gpu,
        view: &Pinhole,
        colour_matrix: [[f32; 3]; 3],
        target: &wgpu::TextureView,
        format: wgpu::TextureFormat,
    ) -> Result<(), GpuError> {
        self.draw_part(gpu, view, colour_matrix, target, format, None)
    }

    /// [`Renderer::draw`] into the target's columns `columns.0..columns.1` only, keeping
    /// the rest of it (a split view: one face drawn over another); `None` draws and
    /// clears the whole target.
    pub fn draw_part(
        &mut self,
        gpu: &Gpu,
        view: &Pinhole,
        colour_matrix: [[f32; 3]; 3],
        target: &wgpu::TextureView,
        format: wgpu::TextureFormat,
        columns: Option<(u32, u32)>,
    ) -> Result<(), GpuError> {
        crate::render::check_view(view)?;
        let device = &gpu.device;
        let uniform_value = GpuView {
            pinhole: GpuPinhole::new(view, NEAR_FAR_MM.0, NEAR_FAR_MM.1),
            colour_rows: colour_matrix.map(|r| [r[0], r[1], r[2], 0.0]),
            texture: [
                self.texels.width as f32,
                self.texels.height as f32,
                if self.overlay_on { 1.0 } else { 0.0 },
                0.0,
            ],
        };
        gpu.queue.write_buffer(&self.view_uniform, 0, bytemuck::bytes_of(&uniform_value));
        if !self.view_pipelines.iter().any(|(f, _)| *f == format) {
            let p = render_pipeline(
                device,
                "view",
                crate::shaders::VIEW,
                &self.view_bind,
                &[Some(POSITION), Some(UV)],
                format,
            );
            self.view_pipelines.push((format, p));
        }
        let size = (view.width, view.height);
        if self.view_depth.as_ref().is_none_or(|(s, _)| *s != size) {
            self.view_depth = Some((size, depth_texture(device, size.0, size.1)));
        }
        let pipeline = &self.view_pipelines.iter().find(|(f, _)| *f == format).expect("just built").1;
        let depth = &self.view_depth.as_ref().expect("just built").1;
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let mut pass = match columns {
                None => begin(&mut encoder, target, Some(depth), 0.0),
                Some((x0, x1)) => {
                    let mut pass = crate::passes::begin_over(&mut encoder, target, depth);
                    let (x0, x1) = (x0.min(view.width), x1.min(view.width));
                    pass.set_scissor_rect(x0, 0, x1.saturating_sub(x0), view.height);
                    pass
                }
            };
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &self.view_group, &[]);
            pass.set_vertex_buffer(0, self.positions.slice(..));
            pass.set_vertex_buffer(1, self.uvs.slice(..));
            pass.set_index_buffer(self.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.index_count, 0, 0..1);
        }
        gpu.queue.submit([encoder.finish()]);
        Ok(())
    }
}

/// The view pass's bindings: uniform, exitance, stretch (holds skin), overlay.
fn view_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    uniform: &wgpu::Buffer,
    exitance: &wgpu::Buffer,
    stretch: &wgpu::Buffer,
    overlay: &wgpu::Buffer,
) -> wgpu::BindGroup {
    group(
        device,
        "view",
        layout,
        &[
            uniform.as_entire_binding(),
            exitance.as_entire_binding(),
            stretch.as_entire_binding(),
            overlay.as_entire_binding(),
        ],
    )
}

use bytemuck::Zeroable as _;
