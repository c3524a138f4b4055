//! Pipeline, pass and texture helpers shared by the renderer's stages.

use crate::Pinhole;
use crate::layout::group;
use wgpu::util::DeviceExt;

pub const MAP_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Depth range of the render passes, mm.
pub const NEAR_FAR_MM: (f32, f32) = (1.0, 1e5);

pub const POSITION: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 12,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &[wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x3,
        offset: 0,
        shader_location: 0,
    }],
};

pub const UV: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 8,
    step_mode: wgpu::VertexStepMode::Vertex,
    attributes: &[wgpu::VertexAttribute {
        format: wgpu::VertexFormat::Float32x2,
        offset: 0,
        shader_location: 1,
    }],
};

/// A shader module and a pipeline layout of one bind group.
fn module_and_layout(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    bind: &wgpu::BindGroupLayout,
) -> (wgpu::ShaderModule, wgpu::PipelineLayout) {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(label),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(bind)],
        immediate_size: 0,
    });
    (module, layout)
}

pub fn compute_pipeline(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    entry: &str,
    bind: &wgpu::BindGroupLayout,
) -> wgpu::ComputePipeline {
    let (module, layout) = module_and_layout(device, label, source, bind);
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: Some(&layout),
        module: &module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    })
}

pub fn render_pipeline(
    device: &wgpu::Device,
    label: &str,
    source: &str,
    bind: &wgpu::BindGroupLayout,
    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
    target: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let (module, layout) = module_and_layout(device, label, source, bind);
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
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

pub fn uniform<T: bytemuck::Pod>(device: &wgpu::Device, label: &str, value: &T) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::bytes_of(value),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    })
}

pub fn depth_texture(device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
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

/// A render pass clearing `target` to `(clear_to, 0, 0, 0)` and `depth` to 1.
pub fn begin<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    depth: Option<&wgpu::TextureView>,
    clear_to: f64,
) -> wgpu::RenderPass<'e> {
    pass(encoder, target, depth, wgpu::LoadOp::Clear(wgpu::Color { r: clear_to, g: 0.0, b: 0.0, a: 0.0 }))
}

/// A render pass that draws over what `target` holds (a fresh depth buffer).
pub fn begin_over<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    depth: &wgpu::TextureView,
) -> wgpu::RenderPass<'e> {
    pass(encoder, target, Some(depth), wgpu::LoadOp::Load)
}

/// A render pass loading `target` by `load`, its depth (if any) cleared to 1.
fn pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    depth: Option<&wgpu::TextureView>,
    load: wgpu::LoadOp<wgpu::Color>,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: None,
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations { load, store: wgpu::StoreOp::Store },
        })],
        depth_stencil_attachment: depth.map(|view| wgpu::RenderPassDepthStencilAttachment {
            view,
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

/// One layer of a texture array as a render target.
pub fn layer_view(texture: &wgpu::Texture, layer: u32) -> wgpu::TextureView {
    texture.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(wgpu::TextureViewDimension::D2),
        base_array_layer: layer,
        array_layer_count: Some(1),
        ..Default::default()
    })
}

/// The shadow map array: `layers` square maps of `size` (a cleared 1 x 1 map when none).
pub fn shadow_maps(
    device: &wgpu::Device,
    encoder: &mut wgpu::CommandEncoder,
    layers: u32,
    size: u32,
) -> wgpu::Texture {
    let side = if layers > 0 { size } else { 1 };
    let maps = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("shadow maps"),
        size: wgpu::Extent3d { width: side, height: side, depth_or_array_layers: layers.max(1) },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: MAP_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        view_formats: &[],
    });
    if layers == 0 {
        drop(begin(encoder, &layer_view(&maps, 0), None, 0.0));
    }
    maps
}

/// A bind group of one uniform.
pub fn uniform_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    buffer: &wgpu::Buffer,
) -> wgpu::BindGroup {
    group(device, "uniform", layout, &[buffer.as_entire_binding()])
}

/// The light's pinhole with its image scaled to fit `size` (a shadow map's pinhole).
pub fn scaled(p: &Pinhole, size: u32) -> Pinhole {
    let s = size as f32 / p.width.max(p.height) as f32;
    Pinhole {
        width: ((p.width as f32 * s).round() as u32).clamp(1, size),
        height: ((p.height as f32 * s).round() as u32).clamp(1, size),
        focal_px: p.focal_px * s,
        centre_px: [p.centre_px[0] * s, p.centre_px[1] * s],
        ..*p
    }
}

/// A square pinhole along a spotlight's axis that holds its cone.
pub fn spot_pinhole(s: &crate::Spotlight, size: u32) -> Pinhole {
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
