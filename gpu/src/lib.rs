//! The GPU relighting renderer: texture-space irradiance from a light rig,
//! the sum-of-Gaussians diffusion as separable blur passes with stretch correction,
//! and the face mesh shaded from a view. The WGSL sources in `shaders/` are the only
//! shader code of the project; the native `dipolar render --backend gpu` and the web
//! viewer both run them through this crate.
//!
//! Inputs are plain f32 data (the native side converts the face bundle and the rig).
//! [`Gpu::renderer`] uploads a face once; [`Renderer::relight`] runs only the passes the
//! rig asks for and says which ran ([`Work`]); [`Renderer::draw`] shades a view into any
//! target. `Gpu::render` (native) does all three and reads the results back.

mod context;
mod layout;
mod pack;
mod passes;
#[cfg(not(target_arch = "wasm32"))]
mod pattern;
mod render;
mod renderer;

pub use context::{Gpu, GpuError};
#[cfg(not(target_arch = "wasm32"))]
pub use pattern::PatternScreen;
pub use render::{Output, Work};
pub use renderer::Renderer;
/// The wgpu this crate renders with (for surfaces and texture views).
pub use wgpu;

/// Most lights of each kind a rig may hold.
pub const MAX_LIGHTS: usize = 8;

/// The WGSL of every pass (common definitions first), as the pipelines compile it.
pub mod shaders {
    /// Pinhole model shared by the passes.
    pub const COMMON: &str = include_str!("../shaders/common.wgsl");
    /// Irradiance into texture space.
    pub const IRRADIANCE: &str =
        concat!(include_str!("../shaders/common.wgsl"), include_str!("../shaders/irradiance.wgsl"));
    /// Sum-of-Gaussians diffusion and local reflection.
    pub const DIFFUSION: &str = include_str!("../shaders/diffusion.wgsl");
    /// Shadow maps.
    pub const SHADOW: &str =
        concat!(include_str!("../shaders/common.wgsl"), include_str!("../shaders/shadow.wgsl"));
    /// The projector window's pattern (`dipolar capture`).
    pub const PATTERN: &str = include_str!("../shaders/pattern.wgsl");
    /// Final shading from the view.
    pub const VIEW: &str =
        concat!(include_str!("../shaders/common.wgsl"), include_str!("../shaders/view.wgsl"));
}

/// An ideal pinhole (square pixels, no lens) in f32: `dipolar_core::camera::Pinhole`
/// as the shaders read it (`shaders/common.wgsl`), made by `From` from the core's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Image size, pixels.
    pub width: u32,
    /// Image size, pixels.
    pub height: u32,
    /// Focal length, pixels (square pixels).
    pub focal_px: f32,
    /// Principal point, pixels.
    pub centre_px: [f32; 2],
    /// Columns: right, down, forward in world coordinates.
    pub world_from_view: [[f32; 3]; 3],
    /// The pinhole's position, mm.
    pub position_mm: [f32; 3],
}

impl From<&dipolar_core::camera::Pinhole> for Pinhole {
    /// The f32 pinhole of `p`, through its horizontal focal length: the GPU renders ideal
    /// pinholes only (a face's camera is one; the fit undoes a lens), so `p`'s lens and
    /// vertical focal length are not carried.
    fn from(p: &dipolar_core::camera::Pinhole) -> Self {
        let r = p.world_from_view_rotation;
        Self {
            width: p.width,
            height: p.height,
            focal_px: p.focal_px as f32,
            centre_px: p.centre_px.as_vec2().to_array(),
            world_from_view: [r.x_axis, r.y_axis, r.z_axis].map(|c| c.as_vec3().to_array()),
            position_mm: p.position_mm.as_vec3().to_array(),
        }
    }
}

/// What a projector shows, in its pixels (a pixel is lit by its centre's value).
#[derive(Debug, Clone, PartialEq)]
pub enum Pattern {
    /// `width_px` lit in every `period_px` along the direction at `angle_rad` from `u`.
    Stripes {
        /// Stripe period, projector pixels.
        period_px: f32,
        /// Lit width per period, projector pixels.
        width_px: f32,
        /// Direction across the stripes, radians from the projector's `u` axis.
        angle_rad: f32,
        /// Shift of the stripes along that direction, projector pixels.
        phase_px: f32,
        /// Linear RGB of the lit pixels.
        colour: [f32; 3],
    },
    /// One line `width_px` wide, `offset_px` from the centre along the direction at `angle_rad`.
    Line {
        /// Width, projector pixels.
        width_px: f32,
        /// Offset of the line from the image centre, projector pixels.
        offset_px: f32,
        /// Direction across the line, radians from the projector's `u` axis.
        angle_rad: f32,
        /// Linear RGB of the lit pixels.
        colour: [f32; 3],
    },
    /// Linear RGB per projector pixel, row-major.
    Image(Vec<[f32; 3]>),
}

/// A projector light.
#[derive(Debug, Clone, PartialEq)]
pub struct Projector {
    /// Pose and intrinsics.
    pub pinhole: Pinhole,
    /// Irradiance on a facing surface at `reference_distance_mm`.
    pub intensity: f32,
    /// Where `intensity` is reached, mm.
    pub reference_distance_mm: f32,
    /// What it shows.
    pub pattern: Pattern,
}

/// A spotlight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spotlight {
    /// Where the light is, mm.
    pub position_mm: [f32; 3],
    /// Unit direction of the cone's axis.
    pub axis: [f32; 3],
    /// Half angle of the cone.
    pub cone_rad: f32,
    /// Soft edge inside the cone (smoothstep).
    pub softness_rad: f32,
    /// Linear RGB.
    pub colour: [f32; 3],
    /// Irradiance on a facing surface at `reference_distance_mm` on the axis.
    pub intensity: f32,
    /// Where `intensity` is reached, mm.
    pub reference_distance_mm: f32,
}

/// The light rig, with the effects it declares.
#[derive(Debug, Clone, PartialEq)]
pub struct Lights {
    /// Projectors.
    pub projectors: Vec<Projector>,
    /// Spotlights.
    pub spotlights: Vec<Spotlight>,
    /// Irradiance everywhere, RGB.
    pub ambient: [f32; 3],
    /// Visibility from each light (shadow maps).
    pub shadows: bool,
    /// Diffusion under the skin (else local reflection).
    pub subsurface: bool,
    /// Rows of the output colour matrix.
    pub colour_matrix: [[f32; 3]; 3],
}

/// The face in texture space (its texels are the capture camera's pixels, possibly
/// downsampled) and its mesh.
#[derive(Debug, Clone, Copy)]
pub struct Face<'a> {
    /// The pinhole whose pixels are the texels.
    pub texels: Pinhole,
    /// Camera-space depth per texel, mm (0: no skin).
    pub depth_mm: &'a [f32],
    /// World-space unit normal per texel.
    pub normals: &'a [[f32; 3]],
    /// Per texel and channel: the basis weights `w_j` then `Rd_total`
    /// (`[(t * 3 + c) * (n + 1) + j]`).
    pub weights: &'a [f32],
    /// The Gaussians' variances, mm^2 (increasing).
    pub variances_mm2: &'a [f32],
    /// Mesh vertices (mm), texture coordinates, triangles.
    pub positions_mm: &'a [[f32; 3]],
    /// Texture coordinates per vertex (`((x + 0.5) / w, (y + 0.5) / h)` of a texel).
    pub uvs: &'a [[f32; 2]],
    /// Triangles, three indices each.
    pub indices: &'a [u32],
}

/// Accuracy knobs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Most taps of one blur pass (wider kernels are sampled with a larger step).
    pub max_taps: u32,
    /// Side of each light's shadow map, texels.
    pub shadow_map_px: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Self { max_taps: 33, shadow_map_px: 2048 }
    }
}

#[cfg(test)]
mod tests;
