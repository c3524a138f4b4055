// Browser test of the web viewer: headless Chromium (WebGPU on SwiftShader) driven by
// playwright-core, against `dipolar view` serving a fitted face: loading, stripes and
// their bleeding, frame times, the canvas against `dipolar render --view` of the same
// state, dragging lights with the mouse, the lights list, the split view and its
// divider, overlays and the readout, pinch zoom and taps by touch, share links, hostile
// input, size limits, a lost device, and the page itself (the panel before a face, drops,
// the file picker by keyboard, a bad file over a good face, the canvas following the
// window and the pixel ratio, links changed in an open tab, resetting the view, slider
// values, fetch errors told apart, compressed bundles).
//
//   node tests/browser/viewer.mjs DIPOLAR_BINARY FACE_DIR WWW_DIR
//
// Prints one JSON line of measurements; exits 1 with the failed check on stderr.
import { spawnSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import http from 'node:http';
import zlib from 'node:zlib';
import os from 'node:os';
import path from 'node:path';
import { decodePng, launch, serve } from './common.mjs';

const [binary, face, www] = process.argv.slice(2);

const step = (what) => console.error(`viewer test: ${what}`);
function check(ok, what) {
  if (!ok) { console.error(`FAILED: ${what}`); process.exitCode = 1; throw new Error(what); }
}

const { server, link } = await serve(binary, face, www);
const base = link.replace(/\?.*$/, '');
const browser = await launch().catch((e) => { server.kill(); throw e; });
const results = {};
try {
  const page = await browser.newPage({ viewport: { width: 1100, height: 850 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  const settle = async (p) => {
    await p.waitForFunction(() => ['ready', 'error'].includes(document.documentElement.dataset.viewerState), null, { timeout: 240000 });
    return p.evaluate(() => ({ state: document.documentElement.dataset.viewerState, error: document.documentElement.dataset.viewerError || '' }));
  };
  const shot = async (p) => decodePng(await p.locator('#view').screenshot());
  const drawn = (p) => p.evaluate(() => window.dipolarViewer.settled());
  step('loading the demo face');
  let start = Date.now();
  await page.goto(link);
  const loaded = await settle(page);
  results.first_frame_ms = Date.now() - start;
  check(loaded.state === 'ready', `the demo face loads to ready (${loaded.error})`);
  await drawn(page);
  const a = await shot(page);
  let lit = 0;
  for (let i = 0; i < a.rgba.length; i += 4) if (a.rgba[i] + a.rgba[i + 1] + a.rgba[i + 2] > 60) lit++;
  results.lit_fraction = lit / (a.width * a.height);
  check(results.lit_fraction > 0.05, `the canvas is not blank (${results.lit_fraction})`);
  // The face is where the capture camera saw it: the default view is that camera, so a
  // canvas pixel shows the texel (the capture pixel) at the same place, scaled; and
  // the canvas is lit there.
  const where = await page.evaluate(([w, h]) => {
    const hits = [];
    for (let y = 0.1; y < 1; y += 0.1) for (let x = 0.1; x < 1; x += 0.1) {
      const p = window.dipolarViewer.probe(x * w, y * h);
      if (p) hits.push({ x, y, texel: p.texel });
    }
    return hits;
  }, [a.width, a.height]);
  const res = (await page.locator('#status').textContent()).match(/(\d+) x (\d+) texels/).slice(1).map(Number);
  const off = where.map((p) => Math.hypot(p.texel[0] + 0.5 - p.x * res[0], p.texel[1] + 0.5 - p.y * res[1]));
  results.face_where_camera_says_max_texels = Math.max(...off);
  check(where.length > 20 && Math.max(...off) < 1.0, `canvas pixels show the capture pixels at their place (${where.length} on the face, worst ${Math.max(...off)} texels off)`);
  const unlit = where.filter((p) => { const i = (Math.floor(p.y * a.height) * a.width + Math.floor(p.x * a.width)) * 4; return a.rgba[i] + a.rgba[i + 1] + a.rgba[i + 2] === 0; });
  check(unlit.length < 0.2 * where.length, `the face is drawn where it is (${unlit.length} of ${where.length} black)`);
  step('moving the stripes');
  // Moving the stripes changes the picture where they move, and only in their colour.
  const state = await page.evaluate(() => window.dipolarViewer.getState());
  const moved = structuredClone(state);
  moved.stripes[0].phase_px += moved.stripes[0].period_px / 2;
  moved.spots = []; moved.ambient = 0;
  const noSpot = structuredClone(state); noSpot.spots = []; noSpot.ambient = 0;
  await page.evaluate((s) => window.dipolarViewer.setState(s), noSpot); await drawn(page);
  const before = await shot(page);
  await page.evaluate((s) => window.dipolarViewer.setState(s), moved); await drawn(page);
  const after = await shot(page);
  let changed = 0;
  for (let i = 0; i < before.rgba.length; i += 4) {
    const d = Math.abs(before.rgba[i] - after.rgba[i]) + Math.abs(before.rgba[i + 2] - after.rgba[i + 2]);
    if (d > 30) changed++;
  }
  results.changed_fraction = changed / (before.width * before.height);
  check(results.changed_fraction > 0.01, `moving the stripes changes the picture (${results.changed_fraction})`);
  // Light bleeds under the skin from the stripes into their gaps, further in red (the
  // longest diffusion length) than in blue: per channel, the gaps' level (10th
  // percentile over the lit face) against the stripes' (90th) is higher in red.
  const contrast = (img, k) => {
    const v = [];
    for (let i = 0; i < img.rgba.length; i += 4) if (img.rgba[i] > 40) v.push(img.rgba[i + k]);
    v.sort((x, y) => x - y);
    return v[Math.floor(v.length * 0.1)] / Math.max(1, v[Math.floor(v.length * 0.9)]);
  };
  results.gap_over_stripe_red = contrast(before, 0);
  results.gap_over_stripe_blue = contrast(before, 2);
  check(results.gap_over_stripe_red > results.gap_over_stripe_blue, `red bleeds into the gaps more than blue (${results.gap_over_stripe_red} vs ${results.gap_over_stripe_blue})`);
  step('frame times');
  // Frame time: the diffusion against plain local shading, while changing the light.
  const timing = async (s) => {
    let total = 0;
    for (let k = 0; k < 5; k++) {
      s.stripes[0].phase_px += 3;
      await page.evaluate((x) => window.dipolarViewer.setState(x), s);
      await drawn(page);
      total += await page.evaluate(() => window.dipolarViewer.frameTimeMs());
    }
    return total / 5;
  };
  results.frame_ms_subsurface = await timing(structuredClone(moved));
  const plain = structuredClone(moved); plain.subsurface = false; plain.shadows = false;
  results.frame_ms_local = await timing(plain);
  step('the viewer against dipolar render --view');
  // The same state rendered by the browser (SwiftShader) and natively (`dipolar render
  // --view`, the viewer's code on the machine's Vulkan): per-channel 8-bit differences.
  const tmp = mkdtempSync(path.join(os.tmpdir(), 'dipolar-viewer-'));
  const compare = async (s, name) => {
    await page.evaluate((x) => window.dipolarViewer.setState(x), s); await drawn(page);
    // The canvas's own pixels: the legend and the divider (page elements over it) hidden.
    const hide = (v) => page.evaluate((v) => { for (const id of ['legend', 'divider']) document.getElementById(id).style.visibility = v; }, v);
    await hide('hidden');
    const b = await page.locator('#view').boundingBox();
    const size = await page.evaluate(() => [document.getElementById('view').width, document.getElementById('view').height]);
    check(Math.abs(b.width - size[0]) < 1 && Math.abs(b.height - size[1]) < 1, `the canvas is shown at its own size (${b.width}x${b.height})`);
    const webPng = await page.screenshot({ clip: { x: Math.round(b.x), y: Math.round(b.y), width: size[0], height: size[1] } });
    await hide('');
    const web = decodePng(webPng);
    const file = path.join(tmp, `${name}.json`), out = path.join(tmp, `${name}.png`);
    writeFileSync(path.join(tmp, `${name}-browser.png`), webPng);
    writeFileSync(file, JSON.stringify(s));
    const r = spawnSync(binary, ['render', face, '--view', file, '--width', String(web.width), '--height', String(web.height), '--out', out]);
    check(r.status === 0, `dipolar render --view runs (${String(r.stderr)})`);
    const native = decodePng(readFileSync(out));
    check(native.width === web.width && native.height === web.height, `same size (${native.width}x${native.height} vs ${web.width}x${web.height})`);
    let sum = 0, over = 0, n = 0;
    for (let i = 0; i < web.rgba.length; i += 4) {
      for (let k = 0; k < 3; k++) {
        const d = Math.abs(web.rgba[i + k] - native.rgba[i + k]);
        sum += d; n++;
        if (d > 8) over++;
      }
    }
    return { mean: sum / n, over8: over / n };
  };
  const plainState = structuredClone(state);
  results.vs_native = await compare(plainState, 'default');
  const fancy = structuredClone(state);
  fancy.camera = { yaw_deg: 15, pitch_deg: 5, zoom: 1.3, pan_mm: [4, -3] };
  fancy.split = { mode: 'constant:skin2', at: 0.6 };
  fancy.overlay = { map: 'ld', channel: 'R', opacity: 0.5 };
  fancy.spots[0].aim_mm = [10, 5, 0];
  results.vs_native_split_overlay = await compare(fancy, 'split-overlay');
  for (const [k, v] of [['default', results.vs_native], ['split + overlay', results.vs_native_split_overlay]]) {
    check(v.mean < 0.25 && v.over8 < 0.002, `${k}: the viewer and dipolar render --view agree (mean ${v.mean.toFixed(3)} levels, ${(100 * v.over8).toFixed(2)} % over 8)`);
  }

  step('dragging lights on the face');
  const box = await page.locator('#view').boundingBox();
  const onPage = (x, y) => [box.x + x * box.width / a.width, box.y + y * box.height / a.height];
  const drag = async (from, to) => {
    await page.mouse.move(...onPage(...from));
    await page.mouse.down();
    for (let k = 1; k <= 5; k++) await page.mouse.move(...onPage(from[0] + (to[0] - from[0]) * k / 5, from[1] + (to[1] - from[1]) * k / 5));
    await page.mouse.up();
    await drawn(page);
  };
  // A point of the face near the canvas centre, and one up and right of it.
  const centre = [a.width / 2, a.height / 2];
  const target = [a.width / 2 + 50, a.height / 2 - 40];
  check(await page.evaluate(([x, y]) => window.dipolarViewer.probe(x, y) !== null, target), 'the drag target is on the face');
  const spotOnly = structuredClone(state);
  spotOnly.stripes = []; spotOnly.ambient = 0; spotOnly.spots[0].cone_deg = 3; spotOnly.spots[0].softness_deg = 1;
  await page.evaluate((s) => window.dipolarViewer.setState(s), spotOnly); await drawn(page);
  const centroid = (img) => {
    let sx = 0, sy = 0, sw = 0;
    for (let y = 0; y < img.height; y++) for (let x = 0; x < img.width; x++) {
      const i = (y * img.width + x) * 4, w = img.rgba[i] + img.rgba[i + 1] + img.rgba[i + 2];
      if (w > 90) { sx += x * w; sy += y * w; sw += w; }
    }
    return [sx / sw, sy / sw];
  };
  await page.selectOption('select[name=light]', 'spot:0');
  await page.selectOption('select[name=drag]', 'light');
  await drag(centre, target);
  const aimed = await page.evaluate(() => window.dipolarViewer.getState());
  const spotAt = centroid(await shot(page));
  results.spot_drag_miss_px = Math.hypot(spotAt[0] - target[0], spotAt[1] - target[1]);
  check(aimed.spots[0].aim_mm.some((v) => v !== 0), `dragging aims the spotlight (${aimed.spots[0].aim_mm})`);
  check(results.spot_drag_miss_px < 25, `the spot lands where it was dragged (${spotAt} vs ${target})`);
  // Stripes follow the pointer: the phase moves by the stripe coordinate dragged over.
  await page.evaluate((s) => window.dipolarViewer.setState(s), noSpot); await drawn(page);
  await page.selectOption('select[name=light]', 'stripes:0');
  const phase0 = (await page.evaluate(() => window.dipolarViewer.getState())).stripes[0].phase_px;
  const striped = await shot(page);
  await drag(centre, [centre[0] + 30, centre[1]]);
  const phase1 = (await page.evaluate(() => window.dipolarViewer.getState())).stripes[0].phase_px;
  const dragged = await shot(page);
  let shifted = 0;
  for (let i = 0; i < striped.rgba.length; i += 4) if (Math.abs(striped.rgba[i] - dragged.rgba[i]) > 30) shifted++;
  results.stripe_drag_phase_px = phase1 - phase0;
  check(Math.abs(phase1 - phase0) > 2 && shifted > 0.01 * striped.width * striped.height, `dragging moves the stripes (phase ${phase0} -> ${phase1}, ${shifted} px changed)`);
  await page.selectOption('select[name=drag]', 'view');

  step('the lights list');
  await page.evaluate((s) => window.dipolarViewer.setState(s), state); await drawn(page);
  await page.click('#add-spot');
  await page.click('#add-stripes');
  let listed = await page.evaluate(() => window.dipolarViewer.getState());
  check(listed.spots.length === 2 && listed.stripes.length === 2, `lights are added (${listed.stripes.length} stripes, ${listed.spots.length} spots)`);
  check((await page.locator('select[name=light] option').count()) === 4, 'the list shows every light');
  await page.click('#remove-light');
  listed = await page.evaluate(() => window.dipolarViewer.getState());
  check(listed.stripes.length === 1, 'the selected light is removed');

  step('split view');
  await page.evaluate((s) => window.dipolarViewer.setState(s), state); await drawn(page);
  const whole = await shot(page);
  const split = structuredClone(state); split.split = { mode: 'constant:skin2', at: 0.5 };
  await page.evaluate((s) => window.dipolarViewer.setState(s), split); await drawn(page);
  const halves = await shot(page);
  let leftDiff = 0, rightDiff = 0;
  for (let y = 0; y < whole.height; y++) for (let x = 0; x < whole.width; x++) {
    const i = (y * whole.width + x) * 4, d = Math.abs(whole.rgba[i] - halves.rgba[i]) + Math.abs(whole.rgba[i + 2] - halves.rgba[i + 2]);
    if (x < whole.width / 2 - 4 && d > 2) leftDiff++;
    if (x > whole.width / 2 + 4 && d > 10) rightDiff++;
  }
  check(leftDiff === 0 && rightDiff > 100, `split: left of the divider unchanged (${leftDiff} px), right of it the other skin (${rightDiff} px)`);
  const handle = await page.locator('#divider').boundingBox();
  await page.mouse.move(handle.x + handle.width / 2, handle.y + 50);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.25, handle.y + 50, { steps: 4 });
  await page.mouse.up();
  const at = (await page.evaluate(() => window.dipolarViewer.getState())).split.at;
  check(Math.abs(at - 0.25) < 0.02, `dragging the divider moves it (${at})`);

  step('overlays and the readout');
  const over = structuredClone(state); over.overlay = { map: 'ld', channel: 'R', opacity: 1 };
  await page.evaluate((s) => window.dipolarViewer.setState(s), over); await drawn(page);
  const legend = await page.locator('#legend').textContent();
  check(await page.locator('#legend').isVisible() && /ld \(R\), mm/.test(legend), `the ld overlay has its scale and unit (${legend})`);
  const overlaid = await shot(page);
  let recoloured = 0;
  for (let i = 0; i < overlaid.rgba.length; i += 4) if (Math.abs(overlaid.rgba[i + 1] - whole.rgba[i + 1]) > 20) recoloured++;
  check(recoloured > 0.05 * whole.width * whole.height, `the overlay recolours the face (${recoloured} px)`);
  over.overlay = { map: 'mask', channel: 'Y', opacity: 1 };
  await page.evaluate((s) => window.dipolarViewer.setState(s), over);
  const reasons = await page.locator('#legend-items li').allTextContents();
  check(reasons.some((r) => /^0: fitted/.test(r)), `the mask overlay lists its reasons (${reasons.join('; ')})`);
  check(!(await page.locator('#legend-ends').isVisible()) && !(await page.locator('#legend-bar').isVisible()), "the mask's legend shows no colour scale's numbers");
  const bad = structuredClone(state); bad.overlay = { map: 'sigma_a', channel: 'Y', opacity: 1 };
  const refused = await page.evaluate((s) => { try { window.dipolarViewer.setState(s); return ''; } catch (e) { return String(e); } }, bad);
  check(/overlay.channel/.test(refused), `a bad overlay is refused with its reason (${refused})`);
  await page.mouse.move(...onPage(...target));
  await page.waitForFunction(() => /ld\s/.test(document.getElementById('readout').textContent));
  const readout = await page.locator('#readout').textContent();
  const probed = await page.evaluate(([x, y]) => window.dipolarViewer.probe(x, y), target);
  check(readout.includes(Number(probed.values.ld.R).toPrecision(3)) && readout.includes(probed.reason), `the readout shows the values under the pointer (${readout})`);

  step('touch: pinch to zoom');
  const touch = await browser.newPage({ viewport: { width: 1100, height: 850 }, hasTouch: true });
  await touch.goto(link);
  check((await settle(touch)).state === 'ready', 'a touch page loads');
  const tbox = await touch.locator('#view').boundingBox();
  const cx = tbox.x + tbox.width / 2, cy = tbox.y + tbox.height / 2;
  const cdp = await touch.context().newCDPSession(touch);
  // A tap reads the parameters there (no hover on a touch screen).
  await cdp.send('Input.dispatchTouchEvent', { type: 'touchStart', touchPoints: [{ x: cx, y: cy, id: 3 }] });
  await cdp.send('Input.dispatchTouchEvent', { type: 'touchEnd', touchPoints: [] });
  await touch.waitForFunction(() => /ld\s/.test(document.getElementById('readout').textContent), null, { timeout: 60000 });
  const fingers = (d) => [{ x: cx - d, y: cy, id: 1 }, { x: cx + d, y: cy, id: 2 }];
  await cdp.send('Input.dispatchTouchEvent', { type: 'touchStart', touchPoints: fingers(40) });
  for (const d of [60, 80]) await cdp.send('Input.dispatchTouchEvent', { type: 'touchMove', touchPoints: fingers(d) });
  await cdp.send('Input.dispatchTouchEvent', { type: 'touchEnd', touchPoints: [] });
  const zoom = (await touch.evaluate(() => window.dipolarViewer.getState())).camera.zoom;
  results.pinch_zoom = zoom;
  check(Math.abs(zoom - 2) < 0.1, `spreading two fingers to twice their distance zooms 2x (${zoom})`);
  // Two fingers moving together pan (0.3 mm per pixel at zoom 1, the face follows them).
  const together = (dx) => [{ x: cx - 40 + dx, y: cy, id: 1 }, { x: cx + 40 + dx, y: cy, id: 2 }];
  await cdp.send('Input.dispatchTouchEvent', { type: 'touchStart', touchPoints: together(0) });
  for (const dx of [25, 50]) await cdp.send('Input.dispatchTouchEvent', { type: 'touchMove', touchPoints: together(dx) });
  await cdp.send('Input.dispatchTouchEvent', { type: 'touchEnd', touchPoints: [] });
  const panned = (await touch.evaluate(() => window.dipolarViewer.getState())).camera;
  check(Math.abs(panned.pan_mm[0] + 50 * 0.3 / 2) < 0.5 && Math.abs(panned.zoom - 2) < 0.1, `two fingers moving together pan (${JSON.stringify(panned)})`);
  await touch.close();

  step('share link');
  // A share link restores the state exactly.
  const shared = await page.evaluate(() => { window.dipolarViewer.setState(window.dipolarViewer.getState()); return window.dipolarViewer.shareUrl(); });
  const expected = await page.evaluate(() => window.dipolarViewer.getState());
  const page2 = await browser.newPage();
  await page2.goto(shared);
  check((await settle(page2)).state === 'ready', 'the share link loads');
  const restored = await page2.evaluate(() => window.dipolarViewer.getState());
  check(JSON.stringify(restored) === JSON.stringify(expected), 'a share link restores the state exactly');
  step('hostile input');
  // Hostile and broken inputs.
  const page3 = await browser.newPage();
  await page3.goto(`${link}#state=${encodeURIComponent('<img src=x onerror="window.pwned=1">')}`);
  check((await settle(page3)).state === 'ready', 'a hostile fragment falls back to the default view');
  const notice = await page3.locator('#notice').textContent();
  check(/could not be restored/.test(notice), `the fallback is announced (${notice})`);
  check(await page3.evaluate(() => window.pwned === undefined && document.querySelectorAll('#notice img').length === 0), 'nothing from the URL becomes HTML');
  for (const [face, says] of [['javascript:alert(1)', 'not an http'], ['/missing.glb', '404'], ['/index.html', 'not a glTF']]) {
    const p = await browser.newPage();
    await p.goto(`${base}?face=${encodeURIComponent(face)}`);
    const r = await settle(p);
    check(r.state === 'error' && r.error.includes(says), `face=${face}: an error saying "${says}" (${r.state}: ${r.error})`);
    await p.close();
  }
  step('oversized bundle');
  // A bundle over the size limit is refused before it is read (the limit lowered to
  // 1000 bytes for the test; the real one is 1 GiB).
  const p4 = await browser.newPage();
  await p4.goto(base);
  await p4.waitForFunction(() => /^No face yet/.test(document.getElementById('status').textContent));
  await p4.evaluate(async () => { window.dipolarViewer.setMaxBundleBytes(1000); await window.dipolarViewer.openUrl('/face.glb'); });
  const big = await settle(p4);
  check(big.state === 'error' && /up to 1 MB/.test(big.error), `an oversized bundle is refused with its size (${big.state}: ${big.error})`);
  await p4.close();
  step('lost device');
  // A lost GPU device is recovered in place (a new device, the face again, the same
  // view); losing it over and over ends in an error, not a loop.
  const p5 = await browser.newPage();
  await p5.goto(link);
  check((await settle(p5)).state === 'ready', 'a fresh page loads the face');
  const viewBefore = structuredClone(state); viewBefore.camera.yaw_deg = 12; viewBefore.overlay = { map: 'ld', channel: 'G', opacity: 0.4 };
  await p5.evaluate((s) => window.dipolarViewer.setState(s), viewBefore);
  const kept = await p5.evaluate(() => window.dipolarViewer.getState());
  // Each loss the page notices counts in data-viewer-losses (a recovery can be over
  // before a poll would see the page loading).
  const loseOnce = async () => {
    const before = await p5.evaluate(() => Number(document.documentElement.dataset.viewerLosses || 0));
    await p5.evaluate(() => window.dipolarViewer.loseDevice());
    // Ask for a frame (the page may already be rebuilding, with no face to set a state on).
    await p5.evaluate(() => { try { window.dipolarViewer.setState(window.dipolarViewer.getState()); } catch { /* recovering */ } });
    await p5.waitForFunction((n) => Number(document.documentElement.dataset.viewerLosses || 0) > n, before, { timeout: 60000 });
    return settle(p5);
  };
  const back = await loseOnce();
  check(back.state === 'ready', `a lost device is recovered (${back.state}: ${back.error})`);
  check(/restored/.test(await p5.locator('#notice').textContent()), 'the recovery is announced');
  check(JSON.stringify(await p5.evaluate(() => window.dipolarViewer.getState())) === JSON.stringify(kept), 'the view survives the recovery');
  await p5.evaluate(() => window.dipolarViewer.settled());
  check((await shot(p5)).rgba.some((v, i) => i % 4 === 0 && v > 40), 'the face is drawn again');
  await loseOnce(); await loseOnce();
  const lost = await loseOnce();
  check(lost.state === 'error' && /device was lost.*4 times/.test(lost.error), `a device lost over and over is reported (${lost.state}: ${lost.error})`);
  await p5.close();
  await thePage(errors);
  check(errors.length === 0, `no uncaught page errors (${errors.join('; ')})`);
  rmSync(tmp, { recursive: true, force: true }); // kept on failure, for a look
  console.log(JSON.stringify(results));
} finally {
  await browser.close();
  server.kill();
}

// The page around the canvas.
async function thePage(errors) {
  step('the page before a face: disabled panel, the file picker by keyboard, a drop on the box');
  const p = await browser.newPage({ viewport: { width: 900, height: 800 } });
  p.on('pageerror', (e) => errors.push(String(e)));
  const settled = async () => {
    await p.waitForFunction(() => ['ready', 'error'].includes(document.documentElement.dataset.viewerState) && !/…$/.test(document.getElementById('status').textContent), null, { timeout: 240000 });
    return p.evaluate(() => document.documentElement.dataset.viewerState);
  };
  await p.goto(base);
  await p.waitForFunction(() => /^No face yet/.test(document.getElementById('status').textContent));
  for (const control of ['#share', '#screenshot', '#reset-view', 'select[name=mode]']) {
    check(await p.locator(control).isDisabled(), `${control} is disabled until a face loads`);
  }
  let reached = false;
  for (let k = 0; k < 30 && !reached; k++) {
    await p.keyboard.press('Tab');
    reached = await p.evaluate(() => document.activeElement?.id === 'file');
  }
  check(reached, 'Tab reaches the "choose one" file picker');
  const dropped = await p.evaluateHandle(async () => {
    const bytes = await (await fetch('/face.glb')).arrayBuffer();
    const dt = new DataTransfer();
    dt.items.add(new File([bytes], 'face.glb', { type: 'model/gltf-binary' }));
    return dt;
  });
  await p.dispatchEvent('#drop', 'drop', { dataTransfer: dropped });
  check(await settled() === 'ready', 'a face dropped on the drop box opens');
  check(!(await p.locator('#share').isDisabled()), 'the panel is enabled once a face is open');

  step('a bad file over a good face; the canvas follows the window and the pixel ratio');
  const initial = await p.evaluate(() => window.dipolarViewer.getState());
  await p.setInputFiles('#file', { name: 'bad.glb', mimeType: 'model/gltf-binary', buffer: Buffer.from('not a face bundle') });
  await p.waitForFunction(() => /could not be opened/.test(document.getElementById('notice').textContent));
  check(await p.evaluate(() => document.documentElement.dataset.viewerState) === 'ready', 'a bad file leaves the open face open');
  await p.evaluate(() => window.dipolarViewer.openUrl('/missing.glb'));
  const missed = await p.evaluate(() => [document.documentElement.dataset.viewerState, document.getElementById('notice').textContent]);
  check(missed[0] === 'ready' && /404/.test(missed[1]), `a face that cannot be fetched leaves the open face open (${missed.join(': ')})`);
  const turned = structuredClone(initial); turned.camera.yaw_deg = 10;
  await p.evaluate((s) => window.dipolarViewer.setState(s), turned);
  await p.evaluate(() => window.dipolarViewer.settled());
  check((await decodePng(await p.locator('#view').screenshot())).rgba.some((v, i) => i % 4 === 0 && v > 40), 'the open face still draws after a bad file');
  const sizes = [];
  for (const width of [700, 1250]) {
    const was = await p.evaluate(() => document.getElementById('view').width);
    await p.setViewportSize({ width, height: 800 });
    await p.waitForFunction((was) => { const c = document.getElementById('view'); return c.width !== was && Math.abs(c.width - c.getBoundingClientRect().width) < 1.5; }, was);
    await p.evaluate(() => window.dipolarViewer.settled());
    const [w, h] = await p.evaluate(() => [document.getElementById('view').width, document.getElementById('view').height]);
    sizes.push(`${w}x${h}`);
    check(await p.evaluate(([x, y]) => window.dipolarViewer.probe(x, y) !== null, [w / 2, h / 2]), `at ${w}x${h} the face is under the canvas centre`);
  }
  check(sizes[0] !== sizes[1], `the canvas's pixels follow its size on screen (${sizes.join(', ')})`);
  results.canvas_sizes = sizes;
  const split = structuredClone(initial); split.split = { mode: 'average', at: 0.5 };
  await p.evaluate((s) => window.dipolarViewer.setState(s), split);
  const [db, cb] = [await p.locator('#divider').boundingBox(), await p.locator('#view').boundingBox()];
  check(Math.abs(db.height - cb.height) < 1.5 && db.y >= cb.y - 0.5, `the divider spans the canvas, no more (${db.height} vs ${cb.height})`);

  step('links in an open tab, reset view, slider values');
  const linked = structuredClone(initial); linked.camera.yaw_deg = 21; linked.camera.zoom = 1.5;
  await p.evaluate((s) => { location.hash = 'state=' + encodeURIComponent(JSON.stringify(s)); }, linked);
  await p.waitForFunction(() => window.dipolarViewer.getState().camera.yaw_deg === 21);
  await p.click('#reset-view');
  const reset = await p.evaluate(() => window.dipolarViewer.getState().camera);
  check(JSON.stringify(reset) === JSON.stringify(initial.camera), `reset view returns to the face's first view (${JSON.stringify(reset)})`);
  const exposure = await p.locator('input[name=exposure] + output').textContent();
  check(/stops$/.test(exposure), `sliders show their value and unit (exposure: ${exposure})`);
  await p.close();

  step('the canvas at device pixel ratio 2');
  const hi = await browser.newPage({ viewport: { width: 900, height: 800 }, deviceScaleFactor: 2 });
  hi.on('pageerror', (e) => errors.push(String(e)));
  await hi.goto(link);
  await hi.waitForFunction(() => document.documentElement.dataset.viewerState === 'ready', null, { timeout: 240000 });
  const ratio = await hi.evaluate(() => { const c = document.getElementById('view'); return c.width / c.getBoundingClientRect().width; });
  check(Math.abs(ratio - 2) < 0.01, `at pixel ratio 2 the canvas has two pixels per CSS pixel (${ratio})`);
  await hi.close();

  step('fetch errors told apart; a compressed bundle');
  const glb = readFileSync(path.join(face, 'face.glb'));
  const gz = zlib.gzipSync(glb, { level: 1 });
  const other = http.createServer((req, res) => {
    if (req.url.startsWith('/no-cors')) {
      res.writeHead(200, { 'Content-Type': 'model/gltf-binary', 'Content-Length': glb.length });
      res.end(glb);
    } else {
      res.writeHead(200, { 'Access-Control-Allow-Origin': '*', 'Content-Type': 'model/gltf-binary', 'Content-Encoding': 'gzip', 'Content-Length': gz.length });
      res.end(gz);
    }
  });
  await new Promise((r) => other.listen(0, '127.0.0.1', r));
  const closed = http.createServer();
  await new Promise((r) => closed.listen(0, '127.0.0.1', r));
  const closedPort = closed.address().port;
  await new Promise((r) => closed.close(r));
  const otherBase = `http://127.0.0.1:${other.address().port}`;
  try {
    for (const [url, want, says] of [
      [`${otherBase}/no-cors/face.glb`, 'error', 'Access-Control-Allow-Origin'],
      [`http://127.0.0.1:${closedPort}/face.glb`, 'error', 'could not reach'],
      [`${otherBase}/gzip/face.glb`, 'ready', ''],
    ]) {
      const q = await browser.newPage();
      await q.goto(`${base}?face=${encodeURIComponent(url)}`);
      await q.waitForFunction(() => ['ready', 'error'].includes(document.documentElement.dataset.viewerState), null, { timeout: 240000 });
      const r = await q.evaluate(() => ({ state: document.documentElement.dataset.viewerState, error: document.documentElement.dataset.viewerError || '' }));
      check(r.state === want && r.error.includes(says), `face=${url}: ${want} ${says} (${r.state}: ${r.error})`);
      await q.close();
    }
  } finally {
    other.close();
  }
}
