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
const stage = document.getElementById('stage');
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

// fetch() says only "Failed to fetch" both for a server that refuses this page (CORS)
// and for one that is not there: an opaque request tells them apart.
async function request(url) {
  try {
    return await fetch(url, { mode: 'cors' });
  } catch (e) {
    const origin = new URL(url).origin;
    if (origin !== location.origin) {
      const answered = await fetch(url, { mode: 'no-cors' }).then(() => true, () => false);
      if (answered) {
        throw new Error(`${origin} answered but does not let this page read the face: it must send Access-Control-Allow-Origin (CORS), or serve the face beside the viewer`);
      }
    }
    throw new Error(`could not reach ${origin} (is the server running, and the address right?): ${url}`);
  }
}

async function fetchBundle(url) {
  setStatus('loading', 'Downloading the face…');
  const response = await request(url);
  if (!response.ok) throw new Error(`could not fetch the face (${response.status} ${response.statusText}): ${url}`);
  // Content-Length counts the bytes sent: compressed ones under Content-Encoding (a
  // header CORS may hide), so it bounds nothing; the limit is on the bytes read.
  const announced = Number(response.headers.get('Content-Length')) || 0;
  const encoded = (response.headers.get('Content-Encoding') || 'identity') !== 'identity';
  if (!encoded && announced > maxBundleBytes) { response.body?.cancel(); throw tooLarge(announced); }
  if (!response.body) return new Uint8Array(await response.arrayBuffer());
  progress.hidden = false;
  if (announced) progress.value = 0; else progress.removeAttribute('value');
  // Read into one buffer of the announced size while the bytes fit it, else in chunks.
  let whole = announced && !encoded ? new Uint8Array(announced) : null;
  const chunks = [];
  let received = 0;
  const reader = response.body.getReader();
  try {
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      if (received + value.length > maxBundleBytes) { reader.cancel(); throw tooLarge(received + value.length); }
      if (whole && received + value.length > whole.length) { chunks.push(whole.subarray(0, received)); whole = null; }
      if (whole) whole.set(value, received); else chunks.push(value);
      received += value.length;
      if (announced) progress.value = Math.min(1, received / announced);
    }
  } finally {
    progress.hidden = true;
  }
  if (whole) return whole.subarray(0, received);
  const bytes = new Uint8Array(received);
  let at = 0;
  for (const c of chunks) { bytes.set(c, at); at += c.length; }
  return bytes;
}

function fragmentState() {
  const match = location.hash.match(/^#state=(.*)$/s);
  if (!match) return null;
  try { return decodeURIComponent(match[1]); } catch { return ''; }
}

// The open face's bytes (kept to rebuild the viewer after a lost GPU device); how many
// devices were lost in a row, and when the last recovery finished.
let bundleBytes = null;
let lossesInARow = 0;
let recoveredAt = null;
// The view a face opens with (what "reset view" returns to).
let initialCamera = null;
let looping = false;

// Opens a face; whether it did. A face that cannot be opened while another is shown
// leaves that one shown (and working), with the reason in the notice.
async function open(bytes, keptState = null) {
  const previous = viewer;
  setStatus('loading', `Preparing the face (${megabytes(bytes.length)})…`);
  drop.hidden = true;
  let created;
  try {
    created = await Viewer.create(canvas, bytes);
  } catch (e) {
    // The new face may have taken the canvas's context: give it back.
    previous?.resize(canvas.width, canvas.height);
    notOpened(String(e));
    return false;
  }
  if (previous) { try { previous.free(); } catch { /* gone with its device */ } }
  viewer = created;
  bundleBytes = bytes;
  const [w, h] = viewer.resolution();
  aspect = h / w;
  fitCanvas();
  initialCamera = JSON.parse(viewer.getState()).camera;
  const linked = keptState ?? fragmentState();
  if (keptState !== null) viewer.setState(keptState);
  else if (linked !== null) applyLinked(linked);
  else showNotice('');
  panel.enable(true);
  syncControls();
  readyStatus = `${viewer.describe()} on ${viewer.adapter()}`;
  setStatus('ready', readyStatus);
  if (!looping) { looping = true; requestAnimationFrame(loop); }
  return true;
}

// A face that could not be opened (read, fetched or prepared): with a face open, that one
// stays, and the notice says why; without, an error and the drop box.
let readyStatus = '';
function notOpened(why) {
  if (viewer) {
    setStatus('ready', readyStatus);
    showNotice(`That face could not be opened (${why}); still showing the previous one.`);
    return;
  }
  panel.enable(false);
  drop.hidden = false;
  setStatus('error', why);
}

// A state from a link (the fragment), or the default view with a notice.
function applyLinked(text) {
  try { viewer.setState(text); showNotice(''); }
  catch (e) { showNotice(`The link's view could not be restored (${e}); showing the default view.`); }
}

// The canvas fills the stage's width at the face's aspect (all of the stage in full
// screen), in whole CSS pixels (a fractional size would be resampled on screen), and its
// pixels follow that size times the screen's pixel ratio.
let aspect = 3 / 4;
function fitCanvas() {
  const ratio = window.devicePixelRatio || 1;
  const full = document.fullscreenElement === stage;
  const cssW = Math.max(1, Math.floor(stage.clientWidth));
  const cssH = Math.max(1, full ? Math.floor(stage.clientHeight) : Math.round(cssW * aspect));
  canvas.style.width = `${cssW}px`;
  canvas.style.height = `${cssH}px`;
  const w = Math.round(cssW * ratio), h = Math.round(cssH * ratio);
  if (w === canvas.width && h === canvas.height) return;
  canvas.width = w;
  canvas.height = h;
  if (viewer) { viewer.resize(w, h); panel.placeDivider(state()); }
}
new ResizeObserver(() => fitCanvas()).observe(stage);
// A new pixel ratio (the window moved to another screen, or zoomed) without a new size.
matchMedia(`(resolution: ${window.devicePixelRatio || 1}dppx)`).addEventListener?.('change', () => fitCanvas());

// A new #state in an open tab (pasted, or a link to the same face): the view follows.
window.addEventListener('hashchange', () => {
  const linked = fragmentState();
  if (viewer && linked !== null) { applyLinked(linked); syncControls(); }
});

function loop() {
  if (!viewer) { looping = false; return; }
  try {
    viewer.frame();
    const ms = viewer.frameTimeMs();
    if (ms > 0) document.getElementById('frame-time').textContent = `last frame ${ms.toFixed(1)} ms`;
  } catch (e) {
    looping = false;
    if (/device was lost/.test(String(e)) && bundleBytes) recover(String(e));
    else setStatus('error', String(e));
    return;
  }
  requestAnimationFrame(loop);
}

// A lost GPU device (a driver reset, the browser reclaiming it): a new device, the face
// uploaded again, the same view. A loss less than a minute after the last recovery
// finished continues a run; the 4th in a run is an error, not a loop. (Timed from the
// recovery, not the first loss: a slow machine's recoveries must not reset the run.)
async function recover(why) {
  const now = Date.now();
  if (recoveredAt === null || now - recoveredAt >= 60000) lossesInARow = 0;
  lossesInARow += 1;
  if (lossesInARow > 3) {
    root.dataset.viewerLosses = String(Number(root.dataset.viewerLosses || 0) + 1);
    setStatus('error', `${why} (${lossesInARow} times in a row, each within a minute of the last recovery: restart the browser, or check its GPU settings)`);
    return;
  }
  root.dataset.viewerLosses = String(Number(root.dataset.viewerLosses || 0) + 1);
  const kept = viewer.getState();
  try { viewer.free(); } catch { /* already gone with the device */ }
  viewer = null;
  setStatus('loading', 'The GPU device was lost; restoring the face…');
  await open(bundleBytes, kept);
  recoveredAt = Date.now();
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
  if (!viewer) return;
  const link = shareUrl();
  history.replaceState(null, '', link);
  try { await navigator.clipboard.writeText(link); showNotice('Link copied.'); }
  catch { showNotice(`Copy this link: ${link}`); }
});
document.getElementById('screenshot').addEventListener('click', () => {
  if (!viewer) return;
  viewer.frame();
  canvas.toBlob((blob) => {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = 'dipolar.png';
    a.click();
  });
});

document.getElementById('reset-view').addEventListener('click', () => {
  if (!viewer || !initialCamera) return;
  update((s) => { s.camera = structuredClone(initialCamera); });
  syncControls();
});
document.getElementById('fullscreen').addEventListener('click', () => {
  if (document.fullscreenElement) document.exitFullscreen();
  else stage.requestFullscreen?.().catch((e) => showNotice(`Full screen was refused (${e.message || e}).`));
});

async function openFile(file) {
  if (!file) return;
  if (file.size > maxBundleBytes) { notOpened(tooLarge(file.size).message); return; }
  if (await open(new Uint8Array(await file.arrayBuffer()))) faceUrl = null;
}
document.getElementById('file').addEventListener('change', (e) => { openFile(e.target.files[0]); e.target.value = ''; });
// A file dropped anywhere on the page opens (the drop box, the canvas, the panel).
const carriesFiles = (e) => [...(e.dataTransfer?.types || [])].includes('Files');
document.addEventListener('dragover', (e) => { if (carriesFiles(e)) { e.preventDefault(); drop.classList.add('over'); } });
document.addEventListener('dragleave', (e) => { if (!e.relatedTarget) drop.classList.remove('over'); });
document.addEventListener('drop', (e) => {
  if (!carriesFiles(e)) return;
  e.preventDefault();
  drop.classList.remove('over');
  openFile(e.dataTransfer.files[0]);
});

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
    try { if (await open(await fetchBundle(safe))) faceUrl = safe; } catch (e) { notOpened(String(e.message || e)); }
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
  setStatus('loading', 'Starting the viewer…');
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
