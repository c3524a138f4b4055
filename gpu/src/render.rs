//! The passes: shadow maps (only with `shadows`), irradiance into texture space, the
//! diffusion (2 blur passes per Gaussian, only with `subsurface`; otherwise one local
//! reflection pass), and the view.

use crate::layout::{Slot, group, layout};
use crate::pack::{GpuBlur, GpuParams, GpuPinhole, GpuProjector, GpuSpot, GpuView};
use crate::{Face, Gpu, GpuError, Lights, Pattern, Pinhole, Settings};
use wgpu::util::DeviceExt;

/// What one render computed, in the face's texture space and in the view.
#[derive(Debug, Clone)]
pub struct Output {
    /// Irradiance per texel (RGB), in the rig's units.
    pub irradiance: Vec<[f32; 3]>,
    /// Exitance per texel (RGB), in irradiance units, before the colour matrix.
    pub exitance: Vec<[f32; 3]>,
    /// The view: RGB after the colour matrix and coverage (1 where the face is seen).
    pub image: Vec<[f32; 4]>,
    /// Passes that ran.
    pub work: Work,
}

/// Passes that ran: the tests check that undeclared effects cost nothing.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Work {
    /// Shadow maps rendered (one per light, with `shadows`).
    pub shadow_passes: u32,
    /// Blur dispatches (two per Gaussian, with `subsurface`).
    pub blur_passes: u32,
    /// Local reflection dispatches (without `subsurface`).
    pub local_passes: u32,
    /// Texels of the grid.
    pub texels: u32,
}

const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_SRC);
const MAP_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const IMAGE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;
/// Depth range of the render passes, mm.
const NEAR_FAR_MM: (f32, f32) = (1.0, 1e5);

impl Gpu {
    /// Renders `face` under `lights` from `view`.
    pub fn render(
        &self,
        face: &Face,
        lights: &Lights,
        settings: &Settings,
        view: &Pinhole,
    ) -> Result<Output, GpuError> {
        check(face, lights, view)?;
        let device = &self.device;
        let (w, h) = (face.texels.width, face.texels.height);
        let texels = (w * h) as usize;
        let n = face.variances_mm2.len();
        let mut work = Work { texels: texels as u32, ..Work::default() };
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
        let positions =
            init("positions", bytemuck::cast_slice(face.positions_mm), wgpu::BufferUsages::VERTEX);
        let uvs = init("uvs", bytemuck::cast_slice(face.uvs), wgpu::BufferUsages::VERTEX);
        let indices = init("indices", bytemuck::cast_slice(face.indices), wgpu::BufferUsages::INDEX);
        let mesh =
            Mesh { positions: &positions, uvs: &uvs, indices: &indices, count: face.indices.len() as u32 };

        // Shadow maps: one layer per light, only when the rig asks for shadows.
        let lights_count = lights.projectors.len() + lights.spotlights.len();
        let layers = if lights.shadows { lights_count as u32 } else { 0 };
        let size = settings.shadow_map_px.clamp(16, 8192);
        let shadow_pinholes: Vec<Pinhole> = lights
            .projectors
            .iter()
            .map(|p| scaled(&p.pinhole, size))
            .chain(lights.spotlights.iter().map(|s| spot_pinhole(s, size)))
            .collect();
        let maps = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow maps"),
            size: wgpu::Extent3d {
                width: if layers > 0 { size } else { 1 },
                height: if layers > 0 { size } else { 1 },
                depth_or_array_layers: layers.max(1),
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: MAP_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let mut encoder = device.create_command_encoder(&Default::default());
        if layers > 0 {
            self.shadow_passes(&mut encoder, &maps, &shadow_pinholes, size, &mesh);
            work.shadow_passes = layers;
        } else {
            // An empty map array still has to be bound: clear its one texel.
            clear(&mut encoder, &maps, 0);
        }
        let maps_view = maps.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(wgpu::TextureViewDimension::D2Array),
            ..Default::default()
        });

        // Lights and irradiance.
        let mut pattern_pixels: Vec<[f32; 4]> = Vec::new();
        let projectors: Vec<GpuProjector> = lights
            .projectors
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let offset = pattern_pixels.len() as u32;
                if let Pattern::Image(pixels) = &p.pattern {
                    pattern_pixels.extend(pixels.iter().map(|c| [c[0], c[1], c[2], 0.0]));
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
        pattern_pixels.push([0.0; 4]);
        let params = GpuParams {
            camera: GpuPinhole::new(&face.texels, NEAR_FAR_MM.0, NEAR_FAR_MM.1),
            ambient: [lights.ambient[0], lights.ambient[1], lights.ambient[2], 0.0],
            counts: [projectors.len() as u32, spots.len() as u32, 0, 0],
        };
        let or_one = |bytes: &[u8]| if bytes.is_empty() { vec![0u8; 256] } else { bytes.to_vec() };
        let read = wgpu::BufferUsages::STORAGE;
        let params = init("params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        let projectors = init("projectors", &or_one(bytemuck::cast_slice(&projectors)), read);
        let spots = init("spots", &or_one(bytemuck::cast_slice(&spots)), read);
        let depth = init("depth", bytemuck::cast_slice(face.depth_mm), read);
        let normals: Vec<[f32; 4]> = face.normals.iter().map(|n| [n[0], n[1], n[2], 0.0]).collect();
        let normals = init("normals", bytemuck::cast_slice(&normals), read);
        let pattern_pixels = init("pattern pixels", bytemuck::cast_slice(&pattern_pixels), read);
        let irradiance = zeros("irradiance", texels * 16);
        let stretch = zeros("stretch", texels * 16);
        let compute = wgpu::ShaderStages::COMPUTE;
        use Slot::{Maps, Read, ReadWrite, Uniform};
        let irradiance_layout = layout(
            device,
            "irradiance",
            compute,
            &[Uniform, Read, Read, Read, Read, Read, Maps, ReadWrite, ReadWrite],
        );
        let irradiance_pipeline =
            self.compute_pipeline("irradiance", crate::shaders::IRRADIANCE, "main", &irradiance_layout);
        let irradiance_group = group(
            device,
            "irradiance",
            &irradiance_layout,
            &[
                params.as_entire_binding(),
                projectors.as_entire_binding(),
                spots.as_entire_binding(),
                depth.as_entire_binding(),
                normals.as_entire_binding(),
                pattern_pixels.as_entire_binding(),
                wgpu::BindingResource::TextureView(&maps_view),
                irradiance.as_entire_binding(),
                stretch.as_entire_binding(),
            ],
        );
        let groups = (w.div_ceil(8), h.div_ceil(8));
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&irradiance_pipeline);
            pass.set_bind_group(0, &irradiance_group, &[]);
            pass.dispatch_workgroups(groups.0, groups.1, 1);
        }

        // Diffusion.
        let weights = init("weights", bytemuck::cast_slice(face.weights), read);
        let exitance = zeros("exitance", texels * 16);
        let (a, b) = (zeros("blur a", texels * 16), zeros("blur b", texels * 16));
        let diffusion_layout =
            layout(device, "diffusion", compute, &[Uniform, Read, Read, ReadWrite, Read, ReadWrite]);
        let blur = |axis: u32, j: u32, sigma_mm: f32, accumulate: bool| GpuBlur {
            size: [w, h, axis, j],
            sigma: [sigma_mm, settings.max_taps.max(3) as f32, n as f32, if accumulate { 1.0 } else { 0.0 }],
        };
        let diffusion_group = |label: &str, uniform: GpuBlur, src: &wgpu::Buffer, dst: &wgpu::Buffer| {
            let uniform = init(label, bytemuck::bytes_of(&uniform), wgpu::BufferUsages::UNIFORM);
            group(
                device,
                label,
                &diffusion_layout,
                &[
                    uniform.as_entire_binding(),
                    src.as_entire_binding(),
                    stretch.as_entire_binding(),
                    dst.as_entire_binding(),
                    weights.as_entire_binding(),
                    exitance.as_entire_binding(),
                ],
            )
        };
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            if lights.subsurface {
                let pipeline =
                    self.compute_pipeline("blur", crate::shaders::DIFFUSION, "blur_pass", &diffusion_layout);
                pass.set_pipeline(&pipeline);
                for (j, &v) in face.variances_mm2.iter().enumerate() {
                    let sigma = v.max(0.0).sqrt();
                    let u_pass = diffusion_group("blur u", blur(0, j as u32, sigma, false), &irradiance, &a);
                    let v_pass = diffusion_group("blur v", blur(1, j as u32, sigma, true), &a, &b);
                    for g in [u_pass, v_pass] {
                        pass.set_bind_group(0, &g, &[]);
                        pass.dispatch_workgroups(groups.0, groups.1, 1);
                        work.blur_passes += 1;
                    }
                }
            } else {
                let pipeline = self.compute_pipeline(
                    "local reflection",
                    crate::shaders::DIFFUSION,
                    "local_reflection",
                    &diffusion_layout,
                );
                pass.set_pipeline(&pipeline);
                let g = diffusion_group("local", blur(0, 0, 0.0, false), &irradiance, &a);
                pass.set_bind_group(0, &g, &[]);
                pass.dispatch_workgroups(groups.0, groups.1, 1);
                work.local_passes += 1;
            }
        }

        // The view.
        let rows = lights.colour_matrix.map(|r| [r[0], r[1], r[2], 0.0]);
        let view_uniform = GpuView {
            pinhole: GpuPinhole::new(view, NEAR_FAR_MM.0, NEAR_FAR_MM.1),
            colour_rows: rows,
            texture: [w as f32, h as f32, 0.0, 0.0],
        };
        let view_uniform = init("view", bytemuck::bytes_of(&view_uniform), wgpu::BufferUsages::UNIFORM);
        let image = self.view_pass(&mut encoder, view, &view_uniform, &exitance, &stretch, &mesh);

        // Read back.
        let irradiance_rb = readback_buffer(device, &mut encoder, &irradiance, texels * 16);
        let exitance_rb = readback_buffer(device, &mut encoder, &exitance, texels * 16);
        let row_bytes = (view.width * 16).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let image_rb = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("image readback"),
            size: u64::from(row_bytes * view.height),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            image.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &image_rb,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row_bytes),
                    rows_per_image: Some(view.height),
                },
            },
            wgpu::Extent3d { width: view.width, height: view.height, depth_or_array_layers: 1 },
        );
        self.queue.submit([encoder.finish()]);
        let rgb = |v: Vec<[f32; 4]>| v.into_iter().map(|p| [p[0], p[1], p[2]]).collect::<Vec<_>>();
        let irradiance = rgb(self.map(&irradiance_rb)?);
        let exitance = rgb(self.map(&exitance_rb)?);
        let padded: Vec<[f32; 4]> = self.map(&image_rb)?;
        let stride = (row_bytes / 16) as usize;
        let image = (0..view.height as usize)
            .flat_map(|y| padded[y * stride..y * stride + view.width as usize].iter().copied())
            .collect();
        Ok(Output { irradiance, exitance, image, work })
    }

    fn compute_pipeline(
        &self,
        label: &str,
        source: &str,
        entry: &str,
        bind: &wgpu::BindGroupLayout,
    ) -> wgpu::ComputePipeline {
        let (module, layout) = self.module_and_layout(label, source, bind);
        self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: Some(&layout),
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
    }

    /// A shader module and a pipeline layout of one bind group.
    fn module_and_layout(
        &self,
        label: &str,
        source: &str,
        bind: &wgpu::BindGroupLayout,
    ) -> (wgpu::ShaderModule, wgpu::PipelineLayout) {
        let module = self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let layout = self.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(bind)],
            immediate_size: 0,
        });
        (module, layout)
    }

    fn render_pipeline(
        &self,
        label: &str,
        source: &str,
        bind: &wgpu::BindGroupLayout,
        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
        target: wgpu::TextureFormat,
    ) -> wgpu::RenderPipeline {
        let (module, layout) = self.module_and_layout(label, source, bind);
        self.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers,
            },
            primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(target.into())],
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    fn shadow_passes(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        maps: &wgpu::Texture,
        pinholes: &[Pinhole],
        size: u32,
        mesh: &Mesh,
    ) {
        let device = &self.device;
        let bind = layout(device, "shadow", wgpu::ShaderStages::VERTEX, &[Slot::Uniform]);
        let pipeline =
            self.render_pipeline("shadow", crate::shaders::SHADOW, &bind, &[Some(POSITION)], MAP_FORMAT);
        let depth = depth_texture(device, size, size);
        for (layer, pinhole) in pinholes.iter().enumerate() {
            let uniform = GpuPinhole::new(pinhole, NEAR_FAR_MM.0, NEAR_FAR_MM.1);
            let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("shadow pinhole"),
                contents: bytemuck::bytes_of(&uniform),
                usage: wgpu::BufferUsages::UNIFORM,
            });
            let g = group(device, "shadow", &bind, &[uniform.as_entire_binding()]);
            let target = maps.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(wgpu::TextureViewDimension::D2),
                base_array_layer: layer as u32,
                array_layer_count: Some(1),
                ..Default::default()
            });
            let mut pass = begin(encoder, &target, &depth, 1e30);
            // The map may be wider than tall: its pinhole's image is the top-left part.
            pass.set_viewport(0.0, 0.0, pinhole.width as f32, pinhole.height as f32, 0.0, 1.0);
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &g, &[]);
            pass.set_vertex_buffer(0, mesh.positions.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.count, 0, 0..1);
        }
    }

    fn view_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        view: &Pinhole,
        uniform: &wgpu::Buffer,
        exitance: &wgpu::Buffer,
        stretch: &wgpu::Buffer,
        mesh: &Mesh,
    ) -> wgpu::Texture {
        let device = &self.device;
        let stages = wgpu::ShaderStages::VERTEX_FRAGMENT;
        let bind = layout(device, "view", stages, &[Slot::Uniform, Slot::Read, Slot::Read]);
        let pipeline = self.render_pipeline(
            "view",
            crate::shaders::VIEW,
            &bind,
            &[Some(POSITION), Some(UV)],
            IMAGE_FORMAT,
        );
        let g = group(
            device,
            "view",
            &bind,
            &[uniform.as_entire_binding(), exitance.as_entire_binding(), stretch.as_entire_binding()],
        );
        let image = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("view"),
            size: wgpu::Extent3d { width: view.width, height: view.height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: IMAGE_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let depth = depth_texture(device, view.width, view.height);
        let target = image.create_view(&Default::default());
        let mut pass = begin(encoder, &target, &depth, 0.0);
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &g, &[]);
        pass.set_vertex_buffer(0, mesh.positions.slice(..));
        pass.set_vertex_buffer(1, mesh.uvs.slice(..));
        pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..mesh.count, 0, 0..1);
        drop(pass);
        image
    }

    fn map<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer) -> Result<Vec<T>, GpuError> {
        let (tx, rx) = std::sync::mpsc::channel();
        buffer.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::Wait { submission_index: None, timeout: None })
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let view = buffer.get_mapped_range(..).map_err(|e| GpuError::Readback(format!("{e:?}")))?;
        let data = bytemuck::cast_slice(&view).to_vec();
        drop(view);
        buffer.unmap();
        Ok(data)
    }
}

struct Mesh<'a> {
    positions: &'a wgpu::Buffer,
    uvs: &'a wgpu::Buffer,
    indices: &'a wgpu::Buffer,
    count: u32,
}

const POSITION: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 12,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &[wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset: 0,
        shader_location: 0,
    }],
};

const UV: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 8,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &[wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x2,
        offset: 0,
        shader_location: 1,
    }],
};

fn depth_texture(device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

fn begin<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    depth: &wgpu::TextureView,
    clear_to: f64,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: None,
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color { r: clear_to, g: 0.0, b: 0.0, a: 0.0 }),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: depth,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(1.0),
                store: wgpu::StoreOp::Discard,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

fn clear(encoder: &mut wgpu::CommandEncoder, maps: &wgpu::Texture, layer: u32) {
    let target = maps.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(wgpu::TextureViewDimension::D2),
        base_array_layer: layer,
        array_layer_count: Some(1),
        ..Default::default()
    });
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("clear"),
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
}

fn readback_buffer(
    device: &wgpu::Device,
    encoder: &mut wgpu::CommandEncoder,
    src: &wgpu::Buffer,
    bytes: usize,
) -> wgpu::Buffer {
    let dst = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: bytes.max(16) as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    encoder.copy_buffer_to_buffer(src, 0, &dst, 0, bytes.max(16) as u64);
    dst
}

/// The light's pinhole with its image scaled to fit `size` (a shadow map's pinhole).
fn scaled(p: &Pinhole, size: u32) -> Pinhole {
    let s = size as f32 / p.width.max(p.height) as f32;
    Pinhole {
        width: ((p.width as f32 * s).round() as u32).max(1),
        height: ((p.height as f32 * s).round() as u32).max(1),
        focal_px: p.focal_px * s,
        centre_px: [p.centre_px[0] * s, p.centre_px[1] * s],
        ..*p
    }
}

/// A square pinhole along a spotlight's axis that holds its cone.
fn spot_pinhole(s: &crate::Spotlight, size: u32) -> Pinhole {
    let f = s.axis;
    let up = if f[1].abs() < 0.9 { [0.0, 1.0, 0.0] } else { [1.0, 0.0, 0.0] };
    let cross = |a: [f32; 3], b: [f32; 3]| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let norm = |a: [f32; 3]| {
        let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        a.map(|v| v / l)
    };
    let right = norm(cross(f, up));
    let down = cross(f, right);
    let half = (s.cone_rad + 0.02).min(1.5);
    Pinhole {
        width: size,
        height: size,
        focal_px: 0.5 * size as f32 / half.tan(),
        centre_px: [0.5 * size as f32; 2],
        world_from_view: [right, down, f],
        position_mm: s.position_mm,
    }
}

fn check(face: &Face, lights: &Lights, view: &Pinhole) -> Result<(), GpuError> {
    let texels = face.texels.width as usize * face.texels.height as usize;
    let n = face.variances_mm2.len();
    let bad = |what: String| Err(GpuError::Input(what));
    if texels == 0 || view.width == 0 || view.height == 0 || view.width > 8192 || view.height > 8192 {
        return bad(format!("texel grid {texels}, view {}x{}", view.width, view.height));
    }
    if face.depth_mm.len() != texels || face.normals.len() != texels {
        return bad(format!(
            "{} depths and {} normals for {texels} texels",
            face.depth_mm.len(),
            face.normals.len()
        ));
    }
    if n == 0 || face.weights.len() != texels * 3 * (n + 1) {
        return bad(format!("{} weights for {texels} texels and {n} Gaussians", face.weights.len()));
    }
    if face.uvs.len() != face.positions_mm.len() || !face.indices.len().is_multiple_of(3) {
        return bad("mesh: texture coordinates per vertex and whole triangles".into());
    }
    if face.indices.iter().any(|&i| i as usize >= face.positions_mm.len()) {
        return bad("mesh: an index past the last vertex".into());
    }
    for p in &lights.projectors {
        if let Pattern::Image(pixels) = &p.pattern {
            if pixels.len() != p.pinhole.width as usize * p.pinhole.height as usize {
                return bad("an image pattern's size differs from its projector's".into());
            }
        }
    }
    Ok(())
}
