// The viewer's speed in headless Chromium (WebGPU on SwiftShader, or a GPU where the
// browser has one): time to the first frame, and frame times by what a change calls
// for, all in one run so their ratios mean something:
//   orbit        a camera move: a redraw only
//   stripes      a light move with the diffusion (irradiance, 14 blur passes, redraw)
//   local        the same light move with plain local shading (no subsurface, no shadows)
//   shadows      the light move with the diffusion and shadow maps
//   split        the light move with a split view (two faces relit)
//   overlay      choosing an overlay (colours computed and uploaded, a redraw)
//   first pick   the first probe (builds the BVH over the mesh), then a probe
//
//   node tests/browser/bench.mjs DIPOLAR_BINARY FACE_DIR WWW_DIR [REPEATS]
//
// `cargo xtask bench-viewer` runs it on the demo face. Prints one JSON line (ms).
import { launch, serve } from './common.mjs';

const [binary, face, www, repeatsArg] = process.argv.slice(2);
const repeats = Number(repeatsArg || 5);
const { server, link } = await serve(binary, face, www);
const browser = await launch();
const out = { repeats };
try {
  const page = await browser.newPage({ viewport: { width: 1300, height: 900 } });
  const start = Date.now();
  await page.goto(link);
  await page.waitForFunction(() => ['ready', 'error'].includes(document.documentElement.dataset.viewerState), null, { timeout: 600000 });
  const state = await page.evaluate(() => document.documentElement.dataset.viewerState);
  if (state !== 'ready') throw new Error(await page.evaluate(() => document.documentElement.dataset.viewerError));
  await page.evaluate(() => window.dipolarViewer.settled());
  out.first_frame_ms = Date.now() - start;
  // The canvas follows the page's layout: fixed at 800 CSS pixels wide (at pixel ratio 1)
  // so that runs compare.
  await page.addStyleTag({ content: '#stage { flex: 0 0 800px !important; }' });
  await page.waitForFunction(() => document.getElementById('view').width === 800);
  out.canvas = await page.evaluate(() => [document.getElementById('view').width, document.getElementById('view').height]);
  out.face = await page.locator('#status').textContent();
  const base = await page.evaluate(() => window.dipolarViewer.getState());
  // Median frame time over `repeats` changes made by `change(state, k)`.
  const frames = async (s0, change) => {
    const times = [];
    for (let k = 0; k < repeats; k++) {
      const s = structuredClone(s0);
      change(s, k);
      await page.evaluate((x) => window.dipolarViewer.setState(x), s);
      await page.evaluate(() => window.dipolarViewer.settled());
      times.push(await page.evaluate(() => window.dipolarViewer.frameTimeMs()));
    }
    times.sort((a, b) => a - b);
    return times[Math.floor(times.length / 2)];
  };
  const moveStripes = (s, k) => { s.stripes[0].phase_px += 3 * (k + 1); };
  const noShadows = { ...structuredClone(base), shadows: false };
  out.orbit_ms = await frames(noShadows, (s, k) => { s.camera.yaw_deg += k + 1; });
  out.stripes_ms = await frames(noShadows, moveStripes);
  out.local_ms = await frames({ ...noShadows, subsurface: false }, moveStripes);
  out.shadows_ms = await frames(base, moveStripes);
  out.split_ms = await frames({ ...noShadows, split: { mode: 'average', at: 0.5 } }, moveStripes);
  out.overlay_ms = await frames(noShadows, (s, k) => { s.overlay = { map: 'ld', channel: 'RGB'[k % 3], opacity: 0.8 }; });
  out.first_probe_ms = await page.evaluate(() => { const t = performance.now(); window.dipolarViewer.probe(400, 300); return performance.now() - t; });
  out.probe_ms = await page.evaluate(() => { const t = performance.now(); window.dipolarViewer.probe(420, 310); return performance.now() - t; });
  out.ratio_stripes_over_local = out.stripes_ms / out.local_ms;
  console.log(JSON.stringify(out));
} finally {
  await browser.close();
  server.kill();
}
