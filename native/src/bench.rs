//! The pipeline stages the criterion benchmarks time (`native/benches/stages.rs`),
//! re-exported from the private modules, and a ready-made GPU relight: not an API, only
//! what the benches call.

pub use crate::capture::validate;
pub use crate::fit::decode::columns;
pub use crate::fit::geometry::triangulate;
pub use crate::fit::hdr::load_and_merge;
pub use crate::fit::pixels::{Compensation, fit_pixels, stream_input};
pub use crate::tables::build_channels;

use crate::render::{Job, Mode, cpu::Effects, face::Face, gpu, lights::Lights, media, rig};
use anyhow::Result;
use dipolar_core::Medium;
use dipolar_core::sog::{GaussianBasis, SogTable};

/// The built-in face under `examples/lights/stripes-and-spots.toml` (shadows and
/// subsurface on), with a device and weight table made once: [`GpuRelight::run`] is one
/// whole GPU relight (irradiance, shadow maps, the sum-of-Gaussians diffusion passes,
/// the view, read-back).
pub struct GpuRelight {
    device: dipolar_gpu::Gpu,
    face: Face,
    media: Vec<Option<[Medium; 3]>>,
    lights: Lights,
    effects: Effects,
    table: SogTable,
}

impl GpuRelight {
    /// Sets up a `width` x `height` texel face; fails without a GPU adapter.
    pub fn new(width: u32, height: u32) -> Result<Self> {
        let face = crate::render::face::builtin_face(width, height)?;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../examples/lights/stripes-and-spots.toml");
        let loaded = rig::load(&path)?;
        let r = &loaded.rig;
        let effects =
            Effects { shadows: r.shadows, subsurface: r.subsurface, colour_matrix: r.colour_matrix };
        let media = media(&face, Mode::Varying)?;
        let table = SogTable::new(&GaussianBasis::skin(), face.model, face.eta)?;
        Ok(Self {
            device: dipolar_gpu::Gpu::new()?,
            lights: Lights::new(&loaded),
            face,
            media,
            effects,
            table,
        })
    }

    /// One relight; returns the number of blur passes it ran.
    pub fn run(&self) -> Result<u32> {
        let job = Job {
            face: &self.face,
            media: &self.media,
            lights: &self.lights,
            effects: self.effects,
            view: &self.face.camera,
        };
        let out = gpu::render(&self.device, &job, &self.table, &dipolar_gpu::Settings::default())?;
        Ok(out.work.blur_passes)
    }
}
