// Browser test of the web viewer: headless Chromium (WebGPU on SwiftShader) driven by
// playwright-core, against `dipolar view` serving a fitted face.
//
//   node tests/browser/viewer.mjs DIPOLAR_BINARY FACE_DIR WWW_DIR
//
// Prints one JSON line of measurements; exits 1 with the failed check on stderr.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import { inflateSync } from 'node:zlib';
import path from 'node:path';

const require = createRequire(path.resolve('tools/package.json'));
const { chromium } = require('playwright-core');
const [binary, face, www] = process.argv.slice(2);

const step = (what) => console.error(`viewer test: ${what}`);
function check(ok, what) {
  if (!ok) { console.error(`FAILED: ${what}`); process.exitCode = 1; throw new Error(what); }
}

// A PNG screenshot as RGBA rows (8-bit RGB or RGBA, no interlace: what Chromium writes).
function decodePng(buf) {
  let pos = 8, width = 0, height = 0, channels = 0;
  const idat = [];
  while (pos < buf.length) {
    const len = buf.readUInt32BE(pos), type = buf.toString('ascii', pos + 4, pos + 8);
    const data = buf.subarray(pos + 8, pos + 8 + len);
    if (type === 'IHDR') { width = data.readUInt32BE(0); height = data.readUInt32BE(4); channels = data[9] === 6 ? 4 : 3; }
    if (type === 'IDAT') idat.push(data);
    pos += 12 + len;
  }
  const raw = inflateSync(Buffer.concat(idat));
  const stride = width * channels, out = Buffer.alloc(width * height * 4);
  let prev = Buffer.alloc(stride);
  for (let y = 0; y < height; y++) {
    const filter = raw[y * (stride + 1)], line = Buffer.from(raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1)));
    for (let i = 0; i < stride; i++) {
      const a = i >= channels ? line[i - channels] : 0, b = prev[i], c = i >= channels ? prev[i - channels] : 0;
      const p = a + b - c, pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
      const pred = [0, a, b, (a + b) >> 1, pa <= pb && pa <= pc ? a : pb <= pc ? b : c][filter];
      line[i] = (line[i] + pred) & 255;
    }
    for (let x = 0; x < width; x++) for (let k = 0; k < 4; k++) out[(y * width + x) * 4 + k] = k < channels ? line[x * channels + k] : 255;
    prev = line;
  }
  return { width, height, rgba: out };
}

// Playwright gives Chromium a fresh temporary profile; the machine has no network.
const server = spawn(binary, ['view', face, '--port', '0', '--www', www], { stdio: ['ignore', 'pipe', 'inherit'] });
process.on('exit', () => server.kill());
const link = await new Promise((resolve, reject) => {
  server.stdout.once('data', (d) => resolve(String(d).trim().split('\n')[0]));
  server.once('exit', (code) => reject(new Error(`dipolar view exited ${code}`)));
});
const base = link.replace(/\?.*$/, '');
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--no-sandbox', '--enable-unsafe-webgpu', '--use-webgpu-adapter=swiftshader', '--enable-features=Vulkan',
    '--use-vulkan=swiftshader', '--use-angle=vulkan', '--disable-background-networking', '--disable-component-update',
    '--disable-sync', '--no-first-run'],
}).catch((e) => { server.kill(); throw e; });
const results = {};
try {
  const page = await browser.newPage({ viewport: { width: 1300, height: 900 } });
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
  // A lost GPU device is reported, not a frozen canvas.
  const p5 = await browser.newPage();
  await p5.goto(link);
  check((await settle(p5)).state === 'ready', 'a fresh page loads the face');
  await p5.evaluate(() => window.dipolarViewer.loseDevice());
  await p5.evaluate(() => window.dipolarViewer.setState(window.dipolarViewer.getState())); // ask for a frame
  await p5.waitForFunction(() => document.documentElement.dataset.viewerState === 'error', null, { timeout: 60000 });
  const lost = await settle(p5);
  check(lost.state === 'error' && /device was lost/.test(lost.error), `a lost device is reported (${lost.state}: ${lost.error})`);
  await p5.close();
  check(errors.length === 0, `no uncaught page errors (${errors.join('; ')})`);
  console.log(JSON.stringify(results));
} finally {
  await browser.close();
  server.kill();
}
