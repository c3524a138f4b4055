// Pointer, touch and keyboard input on the canvas (www/main.js wires it up):
//   one pointer drags: orbit, or with "moves the light" (or Alt held) the selected light:
//     a spotlight aims where the pointer is, stripes follow it across the face;
//   right button or Shift: pan; wheel, or two fingers pinching: zoom; two fingers
//   moving together: pan; arrows orbit, + and - zoom;
//   hovering (or a tap, on a touch screen) reads the parameters under the pointer into
//   the readout.
// Positions are canvas pixels (what the wasm Viewer's picking takes).

export function bindPointer(ctx) {
  const { canvas } = ctx;
  const pointers = new Map();
  let action = null; // 'orbit' | 'pan' | 'light' | 'pinch'
  let pinch = null; // where the two fingers and the camera were when they landed
  let hover = null;

  const canvasXY = (e) => {
    const r = canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * canvas.width / r.width, (e.clientY - r.top) * canvas.height / r.height];
  };
  const spread = () => {
    const [a, b] = [...pointers.values()];
    return { d: Math.hypot(a.x - b.x, a.y - b.y), x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 };
  };

  canvas.addEventListener('contextmenu', (e) => e.preventDefault());
  canvas.addEventListener('pointerdown', (e) => {
    if (!ctx.viewer) return;
    canvas.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (pointers.size === 2) {
      if (action === 'light') ctx.viewer.endDrag();
      action = 'pinch';
      pinch = { ...spread(), camera: ctx.state().camera };
      return;
    }
    if (pointers.size > 2) return;
    const light = ctx.selection();
    if (light && (ctx.dragMovesLight() || e.altKey) && e.button === 0) {
      const [x, y] = canvasXY(e);
      try {
        if (ctx.viewer.beginDrag(light.kind, light.index, x, y)) { action = 'light'; ctx.changed(); return; }
      } catch (err) { ctx.showNotice(String(err)); }
    }
    action = (e.button === 2 || e.shiftKey) ? 'pan' : 'orbit';
  });
  // Two fingers: zoom by their spread, pan by their midpoint, both from where they
  // landed (each finger moves in its own event: applied step by step, the zoom in between
  // would change the pan's scale and the result would depend on the events' order).
  const applyPinch = () => {
    const now = spread(), c = pinch.camera;
    const clamp = (v, lo, hi) => Math.min(hi, Math.max(lo, v));
    const k = 0.3 / c.zoom;
    ctx.update((s) => {
      s.camera.zoom = clamp(c.zoom * now.d / Math.max(1, pinch.d), 0.25, 8);
      s.camera.pan_mm = [c.pan_mm[0] - (now.x - pinch.x) * k, c.pan_mm[1] + (now.y - pinch.y) * k].map((v) => clamp(v, -1000, 1000));
    });
  };
  // A tap: one finger down and up again without moving (touch screens have no hover).
  let tap = null;
  canvas.addEventListener('pointerdown', (e) => {
    tap = e.pointerType !== 'mouse' && pointers.size === 1 ? { id: e.pointerId, x: e.clientX, y: e.clientY } : null;
  });
  const release = (e) => {
    if (e.type === 'pointerup' && tap?.id === e.pointerId && Math.hypot(e.clientX - tap.x, e.clientY - tap.y) < 8 && ctx.viewer) {
      hover = canvasXY(e);
      readout();
    }
    tap = null;
    pointers.delete(e.pointerId);
    if (action === 'light') ctx.viewer?.endDrag();
    if (pointers.size === 0) action = null;
    else if (pointers.size === 1) action = 'orbit';
  };
  canvas.addEventListener('pointerup', release);
  canvas.addEventListener('pointercancel', release);
  canvas.addEventListener('pointermove', (e) => {
    if (!ctx.viewer) return;
    const last = pointers.get(e.pointerId);
    if (!last) { hover = canvasXY(e); requestAnimationFrame(readout); return; }
    const dx = e.clientX - last.x, dy = e.clientY - last.y;
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (action === 'orbit') ctx.orbit(dx * 0.3, -dy * 0.3, 1);
    else if (action === 'pan') ctx.pan(dx, dy);
    else if (action === 'light') {
      const [x, y] = canvasXY(e);
      try { ctx.viewer.dragTo(x, y); ctx.changed(); } catch (err) { ctx.showNotice(String(err)); }
    } else if (action === 'pinch' && pointers.size === 2) {
      applyPinch();
    }
  });
  canvas.addEventListener('pointerleave', () => { hover = null; });
  canvas.addEventListener('wheel', (e) => { e.preventDefault(); ctx.orbit(0, 0, Math.exp(-e.deltaY * 0.001)); }, { passive: false });
  canvas.addEventListener('keydown', (e) => {
    const keys = { ArrowLeft: [-5, 0, 1], ArrowRight: [5, 0, 1], ArrowUp: [0, 5, 1], ArrowDown: [0, -5, 1], '+': [0, 0, 1.1], '=': [0, 0, 1.1], '-': [0, 0, 1 / 1.1] };
    if (keys[e.key]) { e.preventDefault(); ctx.orbit(...keys[e.key]); }
  });

  function readout() {
    if (!hover || !ctx.viewer) return;
    ctx.showProbe(JSON.parse(ctx.viewer.probe(hover[0], hover[1])));
  }
}

// A draggable vertical divider over the canvas: reports its place as a fraction of the
// canvas's width.
export function bindDivider(divider, canvas, onMove) {
  let held = false;
  divider.addEventListener('pointerdown', (e) => { held = true; divider.setPointerCapture(e.pointerId); });
  divider.addEventListener('pointerup', () => { held = false; });
  divider.addEventListener('pointermove', (e) => {
    if (!held) return;
    const r = canvas.getBoundingClientRect();
    onMove(Math.min(1, Math.max(0, (e.clientX - r.left) / r.width)));
  });
  divider.addEventListener('keydown', (e) => {
    const step = { ArrowLeft: -0.02, ArrowRight: 0.02 }[e.key];
    if (step) { e.preventDefault(); onMove(null, step); }
  });
}
