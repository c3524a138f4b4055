//! The uniform and storage structs of the shaders, laid out as WGSL sees them
//! (every member a `vec4`, so std140/std430 agree with `repr(C)`).

use crate::{Pattern, Pinhole, Projector, Spotlight};
use bytemuck::{Pod, Zeroable};

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuPinhole {
    right: [f32; 4],
    down: [f32; 4],
    forward: [f32; 4],
    position: [f32; 4],
    intrinsics: [f32; 4],
    size: [f32; 4],
}

impl GpuPinhole {
    /// `near_mm`, `far_mm` bound the depth range of render passes.
    pub fn new(p: &Pinhole, near_mm: f32, far_mm: f32) -> Self {
        let c = |i: usize| [p.world_from_view[i][0], p.world_from_view[i][1], p.world_from_view[i][2], 0.0];
        Self {
            right: c(0),
            down: c(1),
            forward: c(2),
            position: [p.position_mm[0], p.position_mm[1], p.position_mm[2], 1.0],
            intrinsics: [p.focal_px, p.centre_px[0], p.centre_px[1], 0.0],
            size: [p.width as f32, p.height as f32, near_mm, far_mm],
        }
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuProjector {
    pinhole: GpuPinhole,
    shadow: GpuPinhole,
    colour: [f32; 4],
    pattern: [f32; 4],
    extra: [f32; 4],
}

impl GpuProjector {
    /// `image_offset`: where its image pattern starts in the pattern buffer;
    /// `layer`: its shadow map, if any.
    pub fn new(p: &Projector, shadow: GpuPinhole, image_offset: u32, layer: Option<u32>) -> Self {
        let (colour, pattern, phase) = match &p.pattern {
            Pattern::Stripes { period_px, width_px, angle_rad, phase_px, colour } => {
                (*colour, [0.0, *period_px, *width_px, *angle_rad], *phase_px)
            }
            Pattern::Line { width_px, offset_px, angle_rad, colour } => {
                (*colour, [1.0, *width_px, *offset_px, *angle_rad], 0.0)
            }
            Pattern::Image(_) => ([1.0; 3], [2.0, 0.0, 0.0, 0.0], 0.0),
        };
        Self {
            pinhole: GpuPinhole::new(&p.pinhole, 1.0, 1e5),
            shadow,
            colour: [colour[0], colour[1], colour[2], p.intensity],
            pattern,
            extra: [phase, p.reference_distance_mm, image_offset as f32, layer.map_or(-1.0, |l| l as f32)],
        }
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuSpot {
    position: [f32; 4],
    axis: [f32; 4],
    colour: [f32; 4],
    cone: [f32; 4],
    shadow: GpuPinhole,
}

impl GpuSpot {
    pub fn new(s: &Spotlight, shadow: GpuPinhole, layer: Option<u32>) -> Self {
        let [x, y, z] = s.position_mm;
        let [a, b, c] = s.axis;
        Self {
            position: [x, y, z, s.intensity],
            axis: [a, b, c, s.reference_distance_mm],
            colour: [s.colour[0], s.colour[1], s.colour[2], 0.0],
            cone: [s.cone_rad, s.softness_rad, layer.map_or(-1.0, |l| l as f32), 0.0],
            shadow,
        }
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuParams {
    pub camera: GpuPinhole,
    pub ambient: [f32; 4],
    pub counts: [u32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuBlur {
    pub size: [u32; 4],
    pub sigma: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuView {
    pub pinhole: GpuPinhole,
    pub colour_rows: [[f32; 4]; 3],
    pub texture: [f32; 4],
}
