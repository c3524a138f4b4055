//! The page's entry point (wasm32): a [`Viewer`] holds the face resident on the GPU
//! and redraws the canvas when its state changes; `www/main.js` drives it (loading,
//! input, share links) and reads back nothing but JSON and numbers.

use crate::bundle;
use crate::state::{Frame, State};
use crate::texels::{gpu_face, pinhole};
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
    bundle: bundle::Bundle,
    table: SogTable,
    frame: Frame,
    renderer: Renderer,
    state: State,
    /// What the last state change calls for: new media (mode), relighting, a redraw.
    rebuild: bool,
    relight: bool,
    redraw: bool,
    /// The frame in flight: when its work began, and whether the GPU has finished it.
    started_ms: Option<f64>,
    done: Arc<AtomicBool>,
    last_ms: f64,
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
        let bundle = bundle::parse(&bytes).map_err(js_error)?;
        let size = (canvas.width().max(1), canvas.height().max(1));
        let (gpu, surface, canvas_format) = Gpu::for_canvas(canvas).await.map_err(js_error)?;
        let format = gpu.configure(&surface, canvas_format, size.0, size.1);
        let table = SogTable::new(&GaussianBasis::skin(), bundle.model, bundle.eta).map_err(js_error)?;
        let state = State::default();
        let face = gpu_face(&bundle, state.mode().map_err(js_error)?, &table).map_err(js_error)?;
        let renderer = gpu.renderer(&face.face(), &Settings::default()).map_err(js_error)?;
        let frame = Frame::of(&bundle, pinhole(&bundle));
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
            state,
            rebuild: false,
            relight: true,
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

    /// Replaces the state; a malformed one is refused whole (the error says why) and
    /// the current state stays.
    #[wasm_bindgen(js_name = setState)]
    pub fn set_state(&mut self, json: &str) -> Result<(), JsValue> {
        let next = State::parse(json).map_err(js_error)?;
        let lights_changed = next.stripes != self.state.stripes
            || next.spots != self.state.spots
            || next.shadows != self.state.shadows
            || next.subsurface != self.state.subsurface
            || next.ambient != self.state.ambient;
        self.rebuild |= next.mode != self.state.mode;
        self.relight |= lights_changed || self.rebuild;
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
        }
        let lights = self.frame.lights(&self.state);
        if self.relight {
            self.renderer.relight(&self.gpu, &lights).map_err(js_error)?;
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
        let camera = self.frame.view(&self.state.camera, self.size.0, self.size.1);
        self.renderer.draw(&self.gpu, &camera, lights.colour_matrix, &view, self.format).map_err(js_error)?;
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
        if let Some(start) = self.started_ms {
            if self.done.load(Ordering::Acquire) {
                self.last_ms = now_ms() - start;
                self.started_ms = None;
            }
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

    /// Texels and triangles of the face.
    pub fn describe(&self) -> String {
        let (w, h) = self.bundle.resolution();
        format!("{w} x {h} texels, {} triangles", self.bundle.indices.len() / 3)
    }
}
