//! One render from start to read-back (natively): upload, relight, draw offscreen,
//! read the texture-space results and the image back; and the input checks.

use crate::{Face, GpuError, Lights, MAX_LIGHTS, Pattern, Pinhole};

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

#[cfg(not(target_arch = "wasm32"))]
mod native {
    use super::{Output, check_view};
    use crate::{Face, Gpu, GpuError, Lights, Pinhole, Settings};

    const IMAGE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

    impl Gpu {
        /// Renders `face` under `lights` from `view` and reads everything back.
        pub fn render(
            &self,
            face: &Face,
            lights: &Lights,
            settings: &Settings,
            view: &Pinhole,
        ) -> Result<Output, GpuError> {
            check_view(view)?;
            let mut renderer = self.renderer(face, settings)?;
            let work = renderer.relight(self, lights)?;
            let image = self.draw_image(view, lights.colour_matrix, &mut [(&mut renderer, None)])?;
            let texels = (face.texels.width * face.texels.height) as usize;
            let mut encoder = self.device.create_command_encoder(&Default::default());
            let irradiance_rb = self.readback_buffer(&mut encoder, &renderer.irradiance, texels * 16);
            let exitance_rb = self.readback_buffer(&mut encoder, &renderer.exitance, texels * 16);
            self.queue.submit([encoder.finish()]);
            let rgb = |v: Vec<[f32; 4]>| v.into_iter().map(|p| [p[0], p[1], p[2]]).collect::<Vec<_>>();
            let irradiance = rgb(self.map(&irradiance_rb)?);
            let exitance = rgb(self.map(&exitance_rb)?);
            Ok(Output { irradiance, exitance, image, work })
        }

        /// Draws resident faces from `view` into one offscreen image, in order, each into
        /// its columns (`None`: the whole image, cleared first), and reads it back: RGB
        /// after `colour_matrix`, and coverage. What a split view shows, natively.
        pub fn draw_image(
            &self,
            view: &Pinhole,
            colour_matrix: [[f32; 3]; 3],
            parts: &mut [(&mut crate::Renderer, Option<(u32, u32)>)],
        ) -> Result<Vec<[f32; 4]>, GpuError> {
            check_view(view)?;
            let image = self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("view"),
                size: wgpu::Extent3d { width: view.width, height: view.height, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: IMAGE_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            let target = image.create_view(&Default::default());
            for (renderer, columns) in parts.iter_mut() {
                renderer.draw_part(self, view, colour_matrix, &target, IMAGE_FORMAT, *columns)?;
            }
            let mut encoder = self.device.create_command_encoder(&Default::default());
            let row_bytes = (view.width * 16).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
            let image_rb = self.device.create_buffer(&wgpu::BufferDescriptor {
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
            let padded: Vec<[f32; 4]> = self.map(&image_rb)?;
            let stride = (row_bytes / 16) as usize;
            Ok((0..view.height as usize)
                .flat_map(|y| padded[y * stride..y * stride + view.width as usize].iter().copied())
                .collect())
        }

        /// The texture-space exitance a renderer holds now (RGB per texel).
        pub fn read_exitance(&self, renderer: &crate::Renderer) -> Result<Vec<[f32; 3]>, GpuError> {
            let texels = (renderer.texels().width * renderer.texels().height) as usize;
            let mut encoder = self.device.create_command_encoder(&Default::default());
            let rb = self.readback_buffer(&mut encoder, &renderer.exitance, texels * 16);
            self.queue.submit([encoder.finish()]);
            Ok(self.map::<[f32; 4]>(&rb)?.into_iter().map(|p| [p[0], p[1], p[2]]).collect())
        }

        fn readback_buffer(
            &self,
            encoder: &mut wgpu::CommandEncoder,
            src: &wgpu::Buffer,
            bytes: usize,
        ) -> wgpu::Buffer {
            let dst = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: bytes.max(16) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            encoder.copy_buffer_to_buffer(src, 0, &dst, 0, bytes.max(16) as u64);
            dst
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
}

fn bad<T>(what: String) -> Result<T, GpuError> {
    Err(GpuError::Input(what))
}

/// A view the renderer can draw.
pub(crate) fn check_view(view: &Pinhole) -> Result<(), GpuError> {
    if view.width == 0 || view.height == 0 || view.width > 8192 || view.height > 8192 {
        return bad(format!("view {}x{}: each side 1 to 8192", view.width, view.height));
    }
    Ok(())
}

/// Sizes of a face's data agree.
pub(crate) fn check_face(face: &Face) -> Result<(), GpuError> {
    let texels = face.texels.width as usize * face.texels.height as usize;
    let n = face.variances_mm2.len();
    if texels == 0 {
        return bad("an empty texel grid".into());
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
    Ok(())
}

/// A rig the uniforms can hold.
pub(crate) fn check_lights(lights: &Lights) -> Result<(), GpuError> {
    if lights.projectors.len() > MAX_LIGHTS || lights.spotlights.len() > MAX_LIGHTS {
        return bad(format!("at most {MAX_LIGHTS} projectors and {MAX_LIGHTS} spotlights"));
    }
    for p in &lights.projectors {
        if let Pattern::Image(pixels) = &p.pattern
            && pixels.len() != p.pinhole.width as usize * p.pinhole.height as usize
        {
            return bad("an image pattern's size differs from its projector's".into());
        }
    }
    Ok(())
}
