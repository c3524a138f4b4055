//! A viewer state (`dipolar-view/2`, a share link's `#state=`) rendered natively through
//! the web viewer's own path: the bundle read by `dipolar_face::bundle`, its texels and
//! weights by `dipolar_web::texels`, camera, lights, split and overlay by
//! `dipolar_web::{frame, overlay}`, drawn by the same `dipolar_gpu` renderer. What the
//! browser shows for a link, `dipolar render --view` writes; tests compare the two.

use anyhow::{Context, Result, bail};
use dipolar_core::sog::{GaussianBasis, SogTable};
use dipolar_face::bundle;
use dipolar_gpu::{Gpu, Settings};
use dipolar_web::frame::Frame;
use dipolar_web::overlay;
use dipolar_web::state::State;
use dipolar_web::texels::gpu_face;

/// Reads a state from a file of JSON or from a share link (`...#state=ENCODED`).
pub fn read_state(arg: &str) -> Result<State> {
    let json = if let Some((_, encoded)) = arg.split_once("#state=") {
        percent_decode(encoded).context("the link's #state= is not percent-encoded UTF-8")?
    } else {
        std::fs::read_to_string(arg)
            .with_context(|| format!("{arg}: not a readable state file (or a share link with #state=)"))?
    };
    State::parse(&json).map_err(|e| anyhow::anyhow!("{arg}: {e}"))
}

/// `%XX` escapes decoded (as `decodeURIComponent`); `None` for a bad escape or UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The image (linear RGB, coverage) of `state` on the bundle `glb` in a `width x
/// height` canvas, as the viewer draws it, and the GPU's adapter.
pub fn render_state(gpu: &Gpu, glb: &[u8], state: &State, width: u32, height: u32) -> Result<Vec<[f32; 4]>> {
    if !(1..=8192).contains(&width) || !(1..=8192).contains(&height) {
        bail!("the view's size {width} x {height}: 1 to 8192 pixels a side");
    }
    let bundle = bundle::parse(glb)?;
    let table = SogTable::new(&GaussianBasis::skin(), bundle.model, bundle.eta)?;
    let frame = Frame::of(&bundle);
    let lights = frame.lights(state);
    let view = dipolar_gpu::Pinhole::from(&frame.view(&state.camera, width, height));
    let resident = |mode| -> Result<dipolar_gpu::Renderer> {
        let face = gpu_face(&bundle, mode, &table)?;
        let mut r = gpu.renderer(&face.face(), &Settings::default())?;
        r.relight(gpu, &lights)?;
        Ok(r)
    };
    let mut left = resident(state.mode().map_err(anyhow::Error::msg)?)?;
    if let Some(o) = &state.overlay {
        let (colours, _) = overlay::render(&bundle, o).map_err(anyhow::Error::msg)?;
        left.set_overlay(gpu, Some(&colours))?;
    }
    let image = match (state.split_mode().map_err(anyhow::Error::msg)?, &state.split) {
        (Some(mode), Some(split)) => {
            let mut right = resident(mode)?;
            let divider = (split.at * f64::from(width)).round() as u32;
            gpu.draw_image(
                &view,
                lights.colour_matrix,
                &mut [(&mut left, None), (&mut right, Some((divider, width)))],
            )?
        }
        _ => gpu.draw_image(&view, lights.colour_matrix, &mut [(&mut left, None)])?,
    };
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn share_links_and_state_files_both_read() {
        let json = State::default().to_json();
        let encoded: String = json
            .bytes()
            .map(|b| if b.is_ascii_alphanumeric() { (b as char).to_string() } else { format!("%{b:02X}") })
            .collect();
        let link = format!("http://127.0.0.1:8000/?face=/face.glb#state={encoded}");
        assert_eq!(read_state(&link).unwrap(), State::default());
        let dir = std::env::temp_dir().join(format!("dipolar-view-state-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("state.json");
        std::fs::write(&file, &json).unwrap();
        assert_eq!(read_state(file.to_str().unwrap()).unwrap(), State::default());
        for (bad, says) in [("x#state=%ZZ", "percent-encoded"), ("x#state=%7B", "not a viewer state")] {
            let e = format!("{:#}", read_state(bad).unwrap_err());
            assert!(e.contains(says), "{bad}: {e}");
        }
        let e = format!("{:#}", read_state("/nonexistent/state.json").unwrap_err());
        assert!(e.contains("not a readable state file"), "{e}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
