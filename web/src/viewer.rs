//! The page's entry point (wasm32): a [`Viewer`] holds the face resident on the GPU
//! and redraws the canvas when its state changes; `www/main.js` drives it (loading,
//! input, share links) and reads back nothing but JSON and numbers.

use crate::frame::Frame;
use crate::overlay::{self, Legend};
use crate::probe::Picker;
use crate::state::State;
use crate::texels::gpu_face;
use dipolar_core::relight::Mode;
use dipolar_core::sog::{GaussianBasis, SogTable};
use dipolar_gpu::{Gpu, Renderer, Settings, wgpu};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use wasm_bindgen::prelude::*;

/// A face in a canvas.
#[wasm_bindgen]
pub struct Viewer {
    gpu: Gpu,
    surface: wgpu::Surface<'static>,
    /// The canvas's own format, and the sRGB view format drawn into.
    canvas_format: wgpu::TextureFormat,
    format: wgpu::TextureFormat,
    size: (u32, u32),
    bundle: dipolar_face::Bundle,
    table: SogTable,
    frame: Frame,
    renderer: Renderer,
    /// The split view's face (its mode, its renderer), right of the divider.
    split: Option<(Mode, Renderer)>,
    state: State,
    /// The overlay's texel colours waiting for upload, and its legend.
    overlay: Option<Vec<[f32; 4]>>,
    legend: Option<Legend>,
    /// Built on the first pick (a 640 x 480 face: ~0.6 M triangles).
    picker: Option<Picker>,
    /// A light being dragged: which, and for stripes the coordinate and phase at the grab.
    drag: Option<Drag>,
    /// What the last state change calls for: new media (mode, split mode), relighting,
    /// a new overlay, a redraw.
    rebuild: bool,
    rebuild_split: bool,
    relight: bool,
    reoverlay: bool,
    redraw: bool,
    /// The frame in flight: when its work began, and whether the GPU has finished it.
    started_ms: Option<f64>,
    done: Arc<AtomicBool>,
    last_ms: f64,
}

/// A light under the pointer.
#[derive(Debug, Clone, Copy)]
enum Drag {
    /// Stripes `index`: its stripe coordinate and phase where it was grabbed.
    Stripes { index: usize, grabbed: f64, phase_px: f64 },
    /// Spotlight `index`: aimed at the face under the pointer.
    Spot { index: usize },
}

fn js_error(e: impl std::fmt::Display) -> JsValue {
    JsValue::from_str(&e.to_string())
}

fn now_ms() -> f64 {
    js_sys::Date::now()
}

#[wasm_bindgen]
impl Viewer {
    /// Reads `bytes` (a `.glb` bundle), opens WebGPU on `canvas`, uploads the face.
    pub async fn create(canvas: web_sys::HtmlCanvasElement, bytes: Vec<u8>) -> Result<Viewer, JsValue> {
        let bundle = dipolar_face::bundle::parse(&bytes).map_err(js_error)?;
        let size = (canvas.width().max(1), canvas.height().max(1));
        let (gpu, surface, canvas_format) = Gpu::for_canvas(canvas).await.map_err(js_error)?;
        let format = gpu.configure(&surface, canvas_format, size.0, size.1);
        let table = SogTable::new(&GaussianBasis::skin(), bundle.model, bundle.eta).map_err(js_error)?;
        let state = State::default();
        let face = gpu_face(&bundle, state.mode().map_err(js_error)?, &table).map_err(js_error)?;
        let renderer = gpu.renderer(&face.face(), &Settings::default()).map_err(js_error)?;
        let frame = Frame::of(&bundle);
        Ok(Viewer {
            gpu,
            surface,
            canvas_format,
            format,
            size,
            bundle,
            table,
            frame,
            renderer,
            split: None,
            state,
            overlay: None,
            legend: None,
            picker: None,
            drag: None,
            rebuild: false,
            rebuild_split: false,
            relight: true,
            reoverlay: false,
            redraw: true,
            started_ms: None,
            done: Arc::new(AtomicBool::new(false)),
            last_ms: 0.0,
        })
    }

    /// The state as JSON (what a share link carries).
    #[wasm_bindgen(js_name = getState)]
    pub fn get_state(&self) -> String {
        self.state.to_json()
    }

    /// Replaces the state; a malformed one (or an overlay of a map this face lacks) is
    /// refused whole (the error says why) and the current state stays.
    #[wasm_bindgen(js_name = setState)]
    pub fn set_state(&mut self, json: &str) -> Result<(), JsValue> {
        let next = State::parse(json).map_err(js_error)?;
        self.apply(next).map_err(js_error)
    }

    /// The overlay's colour scale as JSON (`null` without an overlay): a `scale` with
    /// `title`, `unit`, `min`, `max` and CSS `stops`, or the mask's `categories`.
    pub fn legend(&self) -> String {
        serde_json::to_string(&self.legend).unwrap_or_else(|_| "null".into())
    }

    /// What lies under canvas pixel `(x, y)` as JSON (`null` off the face): the world
    /// point, the texel, every map's values there and the mask's reason.
    pub fn probe(&mut self, x: f64, y: f64) -> String {
        let view = self.frame.view(&self.state.camera, self.size.0, self.size.1);
        let picker = self.picker.get_or_insert_with(|| Picker::new(&self.bundle));
        serde_json::to_string(&picker.probe(&self.bundle, &view, x, y)).unwrap_or_else(|_| "null".into())
    }

    /// Grabs light `index` of `kind` (`stripes` or `spot`) at canvas pixel `(x, y)`:
    /// a spotlight turns to aim there, stripes will follow the pointer across the face.
    /// False when the pixel is off the face (nothing is grabbed).
    #[wasm_bindgen(js_name = beginDrag)]
    pub fn begin_drag(&mut self, kind: &str, index: usize, x: f64, y: f64) -> Result<bool, JsValue> {
        self.drag = None;
        let Some(point) = self.pick(x, y) else { return Ok(false) };
        self.drag = match kind {
            "stripes" => {
                let s =
                    self.state.stripes.get(index).ok_or_else(|| js_error(format!("no stripes {index}")))?;
                self.frame.stripe_coordinate(s, point).map(|grabbed| Drag::Stripes {
                    index,
                    grabbed,
                    phase_px: s.phase_px,
                })
            }
            "spot" if index < self.state.spots.len() => Some(Drag::Spot { index }),
            _ => return Err(js_error(format!("no {} light {index}", kind.escape_default()))),
        };
        self.drag_to(x, y)?;
        Ok(self.drag.is_some())
    }

    /// Moves the grabbed light with the pointer (nothing off the face or without a grab).
    #[wasm_bindgen(js_name = dragTo)]
    pub fn drag_to(&mut self, x: f64, y: f64) -> Result<(), JsValue> {
        let (Some(drag), Some(point)) = (self.drag, self.pick(x, y)) else { return Ok(()) };
        let mut next = self.state.clone();
        match drag {
            Drag::Stripes { index, grabbed, phase_px } => {
                let s = &mut next.stripes[index];
                let Some(at) = self.frame.stripe_coordinate(s, point) else { return Ok(()) };
                // The pattern is lit where (coordinate - phase) mod period < width: moving
                // the phase with the coordinate keeps the grabbed stripe under the pointer.
                s.phase_px = (phase_px + at - grabbed).clamp(-1e4, 1e4);
            }
            Drag::Spot { index } => {
                next.spots[index].aim_mm = self.frame.aim_of(point).map(|v| v.clamp(-1e3, 1e3));
            }
        }
        self.apply(next).map_err(js_error)
    }

    /// Lets go of the grabbed light.
    #[wasm_bindgen(js_name = endDrag)]
    pub fn end_drag(&mut self) {
        self.drag = None;
    }

    /// The face point under canvas pixel `(x, y)`.
    fn pick(&mut self, x: f64, y: f64) -> Option<glam::DVec3> {
        let view = self.frame.view(&self.state.camera, self.size.0, self.size.1);
        let picker = self.picker.get_or_insert_with(|| Picker::new(&self.bundle));
        picker.pick(&view, x, y).map(|(p, _)| p)
    }

    /// Takes `next` as the state, marking what it calls for.
    fn apply(&mut self, next: State) -> Result<(), String> {
        if next.overlay != self.state.overlay {
            match &next.overlay {
                Some(o) => {
                    let (colours, legend) = overlay::render(&self.bundle, o)?;
                    self.overlay = Some(colours);
                    self.legend = Some(legend);
                }
                None => {
                    self.overlay = None;
                    self.legend = None;
                }
            }
            self.reoverlay = true;
        }
        let lights_changed = next.stripes != self.state.stripes
            || next.spots != self.state.spots
            || next.shadows != self.state.shadows
            || next.subsurface != self.state.subsurface
            || next.ambient != self.state.ambient;
        self.rebuild |= next.mode != self.state.mode;
        let split_mode = next.split_mode()?;
        self.rebuild_split |= split_mode != self.split.as_ref().map(|(m, _)| *m);
        self.relight |= lights_changed || self.rebuild || self.rebuild_split;
        self.redraw = true;
        self.state = next;
        Ok(())
    }

    /// Destroys the GPU device, as a driver reset would: the next [`Viewer::frame`]
    /// reports the loss (for tests of that path).
    #[wasm_bindgen(js_name = loseDevice)]
    pub fn lose_device(&self) {
        self.gpu.lose();
    }

    /// Resizes the drawing surface (canvas pixels).
    pub fn resize(&mut self, width: u32, height: u32) {
        self.size = (width.max(1), height.max(1));
        self.format = self.gpu.configure(&self.surface, self.canvas_format, self.size.0, self.size.1);
        self.redraw = true;
    }

    /// Draws if anything changed (and the previous frame is done); returns whether it
    /// drew. [`Viewer::frame_time_ms`] then reports the frame's time once the GPU is done.
    pub fn frame(&mut self) -> Result<bool, JsValue> {
        if let Some(why) = self.gpu.lost() {
            return Err(js_error(format!("the GPU device was lost ({why}): reload the page to continue")));
        }
        self.poll();
        if !(self.redraw || self.relight || self.rebuild) || self.started_ms.is_some() {
            return Ok(false);
        }
        let start = now_ms();
        if self.rebuild {
            let mode = self.state.mode().map_err(js_error)?;
            let face = gpu_face(&self.bundle, mode, &self.table).map_err(js_error)?;
            self.renderer = self.gpu.renderer(&face.face(), &Settings::default()).map_err(js_error)?;
            self.rebuild = false;
            self.reoverlay = true;
        }
        if self.rebuild_split {
            self.split = match self.state.split_mode().map_err(js_error)? {
                None => None,
                Some(mode) => {
                    let face = gpu_face(&self.bundle, mode, &self.table).map_err(js_error)?;
                    Some((mode, self.gpu.renderer(&face.face(), &Settings::default()).map_err(js_error)?))
                }
            };
            self.rebuild_split = false;
        }
        if self.reoverlay {
            self.renderer.set_overlay(&self.gpu, self.overlay.as_deref()).map_err(js_error)?;
            self.reoverlay = false;
        }
        let lights = self.frame.lights(&self.state);
        if self.relight {
            self.renderer.relight(&self.gpu, &lights).map_err(js_error)?;
            if let Some((_, r)) = &mut self.split {
                r.relight(&self.gpu, &lights).map_err(js_error)?;
            }
            self.relight = false;
        }
        let texture = self.surface.get_current_texture();
        let texture = match texture {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            other => return Err(js_error(format!("the canvas has no frame to draw into ({other:?})"))),
        };
        let view = texture
            .texture
            .create_view(&wgpu::TextureViewDescriptor { format: Some(self.format), ..Default::default() });
        let camera =
            dipolar_gpu::Pinhole::from(&self.frame.view(&self.state.camera, self.size.0, self.size.1));
        self.renderer.draw(&self.gpu, &camera, lights.colour_matrix, &view, self.format).map_err(js_error)?;
        if let (Some((_, right)), Some(split)) = (&mut self.split, &self.state.split) {
            let divider = (split.at * f64::from(self.size.0)).round() as u32;
            let columns = Some((divider, self.size.0));
            right
                .draw_part(&self.gpu, &camera, lights.colour_matrix, &view, self.format, columns)
                .map_err(js_error)?;
        }
        self.gpu.present(texture);
        self.redraw = false;
        self.done.store(false, Ordering::Release);
        self.gpu.flag_when_done(self.done.clone());
        self.started_ms = Some(start);
        Ok(true)
    }

    /// Whether a drawn frame's GPU work is still in flight.
    pub fn busy(&mut self) -> bool {
        self.poll();
        self.started_ms.is_some()
    }

    fn poll(&mut self) {
        if let Some(start) = self.started_ms
            && self.done.load(Ordering::Acquire)
        {
            self.last_ms = now_ms() - start;
            self.started_ms = None;
        }
    }

    /// The last finished frame's time, ms: from the start of its work (rebuilding,
    /// relighting, drawing) to the GPU finishing it.
    #[wasm_bindgen(js_name = frameTimeMs)]
    pub fn frame_time_ms(&self) -> f64 {
        self.last_ms
    }

    /// The adapter's name ("WebGPU" where the browser does not say).
    pub fn adapter(&self) -> String {
        let name = self.gpu.adapter.split(" (").next().unwrap_or("").trim();
        if name.is_empty() { "WebGPU".into() } else { self.gpu.adapter.clone() }
    }

    /// The face's texel grid, `[width, height]` (the canvas takes its aspect).
    pub fn resolution(&self) -> Vec<u32> {
        let (w, h) = self.bundle.resolution();
        vec![w, h]
    }

    /// Texels and triangles of the face.
    pub fn describe(&self) -> String {
        let (w, h) = self.bundle.resolution();
        format!("{w} x {h} texels, {} triangles", self.bundle.indices.len() / 3)
    }
}
