//! The projector window: borderless and fullscreen on a chosen monitor, patterns drawn
//! pixel for pixel by `dipolar-gpu` and presented vsync-locked. The event loop is
//! pumped from the capture loop's own thread (X11 allows any thread), so
//! [`Window::show`] is synchronous: it returns once the pattern is on screen.
//!
//! winit allows one event loop per process: one [`Window`] (or one [`monitors`] call)
//! per `dipolar` run.

use super::projector::{Cue, Projector};
use anyhow::{Context, Result, bail};
use dipolar_core::sequence::SequenceSpec;
use dipolar_gpu::{Gpu, PatternScreen};
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::dpi::{PhysicalPosition, PhysicalSize};
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::monitor::MonitorHandle;
use winit::platform::pump_events::EventLoopExtPumpEvents;
use winit::platform::x11::EventLoopBuilderExtX11;
use winit::window::{Fullscreen, WindowAttributes, WindowId};

/// A monitor as `--projector-list` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Monitor {
    /// Index, for `--projector INDEX`.
    pub index: usize,
    /// The name the system gives it (`HDMI-1`...), for `--projector NAME`.
    pub name: String,
    /// Size, pixels.
    pub size: [u32; 2],
    /// Top-left corner on the desktop, pixels.
    pub position: [i32; 2],
    /// Refresh rate, Hz, when the system reports one.
    pub refresh_hz: Option<f64>,
}

impl Monitor {
    /// Whether `--projector choice` names this monitor (by name or index).
    pub fn is(&self, choice: &str) -> bool {
        self.name == choice || choice.parse::<usize>().ok() == Some(self.index)
    }
}

fn event_loop() -> Result<EventLoop<()>> {
    EventLoop::builder()
        .with_any_thread(true)
        .build()
        .context("opening the display for the projector window (is DISPLAY set, and an X server running?)")
}

fn describe(index: usize, m: &MonitorHandle) -> Monitor {
    let size = m.size();
    let position = m.position();
    Monitor {
        index,
        name: m.name().unwrap_or_else(|| format!("monitor-{index}")),
        size: [size.width, size.height],
        position: [position.x, position.y],
        refresh_hz: m.refresh_rate_millihertz().map(|mhz| f64::from(mhz) / 1000.0),
    }
}

/// What the window's event handler has seen.
#[derive(Default)]
struct App {
    choice: Option<String>,
    monitors: Vec<Monitor>,
    window: Option<Arc<winit::window::Window>>,
    size: Option<PhysicalSize<u32>>,
    error: Option<String>,
    closed: bool,
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        let handles: Vec<MonitorHandle> = event_loop.available_monitors().collect();
        self.monitors = handles.iter().enumerate().map(|(i, m)| describe(i, m)).collect();
        let Some(choice) = self.choice.clone() else { return };
        if self.window.is_some() {
            return;
        }
        let found = self.monitors.iter().position(|m| m.is(&choice));
        let Some(i) = found else {
            self.error = Some(format!(
                "no monitor `{choice}` (monitors: {})",
                self.monitors
                    .iter()
                    .map(|m| format!("{} {}", m.index, m.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
            return;
        };
        let m = &self.monitors[i];
        // Without a window manager fullscreen is not honoured: place and size it too.
        let attributes = WindowAttributes::default()
            .with_title("dipolar projector")
            .with_decorations(false)
            .with_position(PhysicalPosition::new(m.position[0], m.position[1]))
            .with_inner_size(PhysicalSize::new(m.size[0], m.size[1]))
            .with_fullscreen(Some(Fullscreen::Borderless(Some(handles[i].clone()))));
        match event_loop.create_window(attributes) {
            Ok(w) => {
                self.size = Some(w.inner_size());
                self.window = Some(Arc::new(w));
            }
            Err(e) => self.error = Some(format!("creating the projector window: {e}")),
        }
    }

    fn window_event(&mut self, _: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::Resized(size) => self.size = Some(size),
            WindowEvent::CloseRequested | WindowEvent::Destroyed => self.closed = true,
            _ => {}
        }
    }
}

/// The monitors the display has.
pub fn monitors() -> Result<Vec<Monitor>> {
    let mut event_loop = event_loop()?;
    let mut app = App::default();
    let start = Instant::now();
    while app.monitors.is_empty() && start.elapsed() < Duration::from_secs(2) {
        event_loop.pump_app_events(Some(Duration::from_millis(20)), &mut app);
    }
    Ok(app.monitors)
}

/// The projector window.
pub struct Window {
    event_loop: EventLoop<()>,
    app: App,
    gpu: Gpu,
    screen: PatternScreen,
    sequence: SequenceSpec,
    lit: Vec<u8>,
}

impl Window {
    /// Opens the window on monitor `choice` (name or index), and the sequence `sequence`
    /// makes of the monitor's size (an error when it does not fit the rig); checks that
    /// the window covers the monitor.
    pub fn open(choice: &str, sequence: impl FnOnce([u32; 2]) -> Result<SequenceSpec>) -> Result<Window> {
        let mut event_loop = event_loop()?;
        let mut app = App { choice: Some(choice.to_string()), ..App::default() };
        let start = Instant::now();
        while app.window.is_none() && app.error.is_none() && start.elapsed() < Duration::from_secs(5) {
            event_loop.pump_app_events(Some(Duration::from_millis(20)), &mut app);
        }
        if let Some(e) = &app.error {
            bail!("--projector {choice}: {e}");
        }
        let monitor = app
            .monitors
            .iter()
            .find(|m| m.is(choice))
            .cloned()
            .with_context(|| format!("--projector {choice}: no window after 5 s"))?;
        let sequence =
            sequence(monitor.size).with_context(|| format!("--projector {choice} ({})", monitor.name))?;
        let (w, h) = (sequence.width_px, sequence.height_px);
        loop {
            event_loop.pump_app_events(Some(Duration::from_millis(20)), &mut app);
            if let Some(e) = &app.error {
                bail!("--projector {choice}: {e}");
            }
            let ready = app.window.is_some() && app.size == Some(PhysicalSize::new(w, h));
            if ready {
                break;
            }
            if start.elapsed() > Duration::from_secs(10) {
                bail!(
                    "--projector {choice}: the window is {:?}, not the projector's {w}x{h}, after 10 s",
                    app.size.map(|s| (s.width, s.height)),
                );
            }
        }
        let window = app.window.clone().context("the projector window")?;
        let (gpu, surface) = Gpu::for_window(window)?;
        let screen = PatternScreen::new(&gpu, surface, w, h)?;
        Ok(Window { event_loop, app, gpu, screen, sequence, lit: vec![0; w as usize * h as usize] })
    }

    /// The sequence it shows.
    pub fn sequence(&self) -> &SequenceSpec {
        &self.sequence
    }

    /// The GPU adapter drawing the window.
    pub fn adapter(&self) -> &str {
        &self.gpu.adapter
    }
}

impl Projector for Window {
    fn show(&mut self, cue: &Cue<'_>) -> Result<()> {
        self.event_loop.pump_app_events(Some(Duration::ZERO), &mut self.app);
        if self.app.closed {
            bail!("the projector window was closed");
        }
        let w = self.sequence.width_px as usize;
        for (row, line) in self.lit.chunks_mut(w).enumerate() {
            for (column, p) in line.iter_mut().enumerate() {
                let level = self.sequence.level(cue.image, column as u32, row as u32);
                *p = (level * dipolar_core::sequence::PROJECTOR_LEVELS).round() as u8;
            }
        }
        let tint = match cue.primary {
            None => [1.0; 3],
            Some(p) => {
                let mut t = [0.0; 3];
                t[p.channel()] = 1.0;
                t
            }
        };
        self.screen.show(&self.gpu, &self.lit, tint).context("showing a pattern on the projector")?;
        Ok(())
    }
}
