// The Dipolar viewer page: loads a face bundle, drives the wasm Viewer (web/src/viewer.rs)
// and keeps its state in the URL fragment (docs/share-link.md); the panel is panel.js,
// pointer and keyboard input pointer.js. Nothing from the URL or a file is ever inserted
// as HTML: messages go through textContent.
import init, { Viewer } from './pkg/dipolar_web.js';
import { bindPanel } from './panel.js';
import { bindDivider, bindPointer } from './pointer.js';

const root = document.documentElement;
const canvas = document.getElementById('view');
const statusEl = document.getElementById('status');
const progress = document.getElementById('progress');
const notice = document.getElementById('notice');
const drop = document.getElementById('drop');
let viewer = null;
let faceUrl = null;
// Largest bundle the page reads (1 GiB; a 2700 x 1700 face is about 600 MB): larger ones
// are refused before their bytes are read, from Content-Length or the file's size.
let maxBundleBytes = 1 << 30;
const megabytes = (n) => `${Math.ceil(n / 1048576)} MB`;
const tooLarge = (n) => new Error(`the face is ${megabytes(n)}: this viewer opens bundles up to ${megabytes(maxBundleBytes)}`);

function setStatus(state, text) {
  root.dataset.viewerState = state;
  if (state === 'error') root.dataset.viewerError = text; else delete root.dataset.viewerError;
  statusEl.textContent = text;
}

function showNotice(text) {
  notice.textContent = text;
  notice.hidden = !text;
}

// Only http(s) URLs and paths on this site: never javascript:, data: or the like.
function safeUrl(text) {
  try {
    const url = new URL(text, location.href);
    return (url.protocol === 'http:' || url.protocol === 'https:') ? url.href : null;
  } catch { return null; }
}

async function fetchBundle(url) {
  const response = await fetch(url, { mode: 'cors' });
  if (!response.ok) throw new Error(`could not fetch the face (${response.status} ${response.statusText}): ${url}`);
  const total = Number(response.headers.get('Content-Length')) || 0;
  if (total > maxBundleBytes) { response.body?.cancel(); throw tooLarge(total); }
  if (!response.body) return new Uint8Array(await response.arrayBuffer());
  if (!total) {
    // No announced size: count while reading, stop at the limit.
    const chunks = [];
    let received = 0;
    const reader = response.body.getReader();
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      received += value.length;
      if (received > maxBundleBytes) { reader.cancel(); throw tooLarge(received); }
      chunks.push(value);
    }
    const bytes = new Uint8Array(received);
    let at = 0;
    for (const c of chunks) { bytes.set(c, at); at += c.length; }
    return bytes;
  }
  progress.hidden = false;
  const reader = response.body.getReader();
  const bytes = new Uint8Array(total);
  let received = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    if (received + value.length > total) throw new Error('the server sent more than it announced');
    bytes.set(value, received);
    received += value.length;
    progress.value = received / total;
  }
  progress.hidden = true;
  return bytes.subarray(0, received);
}

function fragmentState() {
  const match = location.hash.match(/^#state=(.*)$/s);
  if (!match) return null;
  try { return decodeURIComponent(match[1]); } catch { return ''; }
}

// The open face's bytes (kept to rebuild the viewer after a lost GPU device), and when
// devices were lost.
let bundleBytes = null;
let losses = [];

async function open(bytes, keptState = null) {
  setStatus('loading', 'Preparing the face…');
  drop.hidden = true;
  bundleBytes = bytes;
  try {
    viewer = await Viewer.create(canvas, bytes);
  } catch (e) {
    viewer = null;
    drop.hidden = false;
    setStatus('error', String(e));
    return;
  }
  const linked = keptState ?? fragmentState();
  if (keptState !== null) viewer.setState(keptState);
  else if (linked !== null) {
    try { viewer.setState(linked); showNotice(''); }
    catch (e) { showNotice(`The link's view could not be restored (${e}); showing the default view.`); }
  }
  syncControls();
  setStatus('ready', `${viewer.describe()} on ${viewer.adapter()}`);
  requestAnimationFrame(loop);
}

function loop() {
  if (!viewer) return;
  try {
    viewer.frame();
    const ms = viewer.frameTimeMs();
    if (ms > 0) document.getElementById('frame-time').textContent = `last frame ${ms.toFixed(1)} ms`;
  } catch (e) {
    if (/device was lost/.test(String(e)) && bundleBytes) recover(String(e));
    else setStatus('error', String(e));
    return;
  }
  requestAnimationFrame(loop);
}

// A lost GPU device (a driver reset, the browser reclaiming it): a new device, the face
// uploaded again, the same view. More than 3 losses in a minute: an error, not a loop.
async function recover(why) {
  const now = Date.now();
  losses = losses.filter((t) => now - t < 60000);
  losses.push(now);
  if (losses.length > 3) {
    root.dataset.viewerLosses = String(Number(root.dataset.viewerLosses || 0) + 1);
    setStatus('error', `${why} (${losses.length} times in a minute: restart the browser, or check its GPU settings)`);
    return;
  }
  root.dataset.viewerLosses = String(Number(root.dataset.viewerLosses || 0) + 1);
  const kept = viewer.getState();
  try { viewer.free(); } catch { /* already gone with the device */ }
  viewer = null;
  setStatus('loading', 'The GPU device was lost; restoring the face…');
  await open(bundleBytes, kept);
  if (viewer) showNotice('The GPU device was lost and has been restored.');
}

function state() { return JSON.parse(viewer.getState()); }
function update(change) {
  const s = state();
  change(s);
  viewer.setState(JSON.stringify(s));
}

// What the panel and the pointer share.
const ctx = {
  canvas,
  get viewer() { return viewer; },
  state,
  update,
  showNotice,
  orbit,
  pan,
  selection: () => panel.selection(),
  dragMovesLight: () => panel.dragMovesLight(),
  changed: () => panel.sync(),
  showProbe: (p) => panel.showProbe(p),
};
const panel = bindPanel(ctx);
const syncControls = () => panel.sync();
bindPointer(ctx);
bindDivider(document.getElementById('divider'), canvas, (at, step) => {
  if (!viewer) return;
  update((s) => { if (s.split) s.split.at = Math.min(1, Math.max(0, at ?? s.split.at + step)); });
  syncControls();
});

function orbit(yaw, pitch, zoom) {
  if (!viewer) return;
  update((s) => {
    s.camera.yaw_deg = Math.max(-180, Math.min(180, s.camera.yaw_deg + yaw));
    s.camera.pitch_deg = Math.max(-85, Math.min(85, s.camera.pitch_deg + pitch));
    s.camera.zoom = Math.max(0.25, Math.min(8, s.camera.zoom * zoom));
  });
}

// Pan by a pointer's move in CSS pixels: about 0.3 mm per pixel at zoom 1.
function pan(dx, dy) {
  if (!viewer) return;
  update((s) => {
    const k = 0.3 / s.camera.zoom;
    s.camera.pan_mm = [s.camera.pan_mm[0] - dx * k, s.camera.pan_mm[1] + dy * k].map((v) => Math.max(-1000, Math.min(1000, v)));
  });
}

function shareUrl() {
  const url = new URL(location.href);
  url.hash = 'state=' + encodeURIComponent(viewer.getState());
  if (faceUrl) url.searchParams.set('face', faceUrl);
  return url.href;
}

document.getElementById('share').addEventListener('click', async () => {
  const link = shareUrl();
  history.replaceState(null, '', link);
  try { await navigator.clipboard.writeText(link); showNotice('Link copied.'); }
  catch { showNotice(`Copy this link: ${link}`); }
});
document.getElementById('screenshot').addEventListener('click', () => {
  viewer.frame();
  canvas.toBlob((blob) => {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = 'dipolar.png';
    a.click();
  });
});

async function openFile(file) {
  if (!file) return;
  faceUrl = null;
  if (file.size > maxBundleBytes) { drop.hidden = false; setStatus('error', tooLarge(file.size).message); return; }
  await open(new Uint8Array(await file.arrayBuffer()));
}
document.getElementById('file').addEventListener('change', (e) => openFile(e.target.files[0]));
canvas.addEventListener('dragover', (e) => e.preventDefault());
canvas.addEventListener('drop', (e) => { e.preventDefault(); openFile(e.dataTransfer.files[0]); });

window.dipolarViewer = {
  getState: () => (viewer ? state() : null),
  setState: (json) => {
    if (!viewer) throw new Error('no face loaded');
    viewer.setState(typeof json === 'string' ? json : JSON.stringify(json));
    syncControls();
  },
  shareUrl: () => (viewer ? shareUrl() : null),
  // The face under canvas pixel (x, y): point, texel, the maps' values, the mask's reason.
  probe: (x, y) => (viewer ? JSON.parse(viewer.probe(x, y)) : null),
  // The overlay's colour scale (null without an overlay).
  legend: () => (viewer ? JSON.parse(viewer.legend()) : null),
  frameTimeMs: () => (viewer ? viewer.frameTimeMs() : null),
  // Destroy the GPU device as a driver reset would (tests of the recovery).
  loseDevice: () => viewer?.loseDevice(),
  // Lower the size limit (tests; pages that embed the viewer on small devices).
  setMaxBundleBytes: (n) => { if (Number.isFinite(n) && n > 0) maxBundleBytes = Math.min(n, 1 << 30); },
  // Open a face by URL, as ?face= does.
  openUrl: async (url) => {
    const safe = safeUrl(url);
    if (!safe) { setStatus('error', 'The face address is not an http(s) URL.'); return; }
    faceUrl = safe;
    try { await open(await fetchBundle(safe)); } catch (e) { drop.hidden = false; setStatus('error', String(e.message || e)); }
  },
  // Resolves once the current state is drawn and the GPU has finished it.
  settled: () => new Promise((resolve) => {
    const wait = () => { if (viewer && !viewer.busy() && !viewer.frame()) resolve(); else setTimeout(wait, 1); };
    wait();
  }),
};

async function start() {
  setStatus('loading', 'Loading…');
  if (!navigator.gpu) {
    setStatus('error', 'This browser has no WebGPU. Use a current Chrome, Edge or Safari (or enable WebGPU in its settings), then reload.');
    return;
  }
  await init();
  const asked = new URLSearchParams(location.search).get('face');
  if (asked === null) {
    drop.hidden = false;
    setStatus('loading', 'No face yet: drop one or choose a file.');
    return;
  }
  faceUrl = safeUrl(asked);
  if (!faceUrl) {
    setStatus('error', 'The face= address is not an http(s) URL.');
    drop.hidden = false;
    return;
  }
  try {
    await open(await fetchBundle(faceUrl));
  } catch (e) {
    drop.hidden = false;
    setStatus('error', String(e.message || e));
  }
}

start().catch((e) => setStatus('error', String(e)));
