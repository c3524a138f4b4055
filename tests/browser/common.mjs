// What the browser test and the viewer benchmark share: `dipolar view` serving a face,
// headless Chromium with WebGPU on SwiftShader, and a PNG decoder for screenshots. Run
// from the repository root. The launch flags (below) are all needed: with fewer, compute
// works but presenting to the canvas loses the device; the network ones because these
// machines have none.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import { inflateSync } from 'node:zlib';
import path from 'node:path';

const require = createRequire(path.resolve('tools/package.json'));
const { chromium } = require('playwright-core');

// A PNG screenshot as RGBA rows (8-bit RGB or RGBA, no interlace: what Chromium writes).
export function decodePng(buf) {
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


// `dipolar view FACE` on a free port: the server process and the link it prints.
export async function serve(binary, face, www) {
  const server = spawn(binary, ['view', face, '--port', '0', '--www', www], { stdio: ['ignore', 'pipe', 'inherit'] });
  process.on('exit', () => server.kill());
  const link = await new Promise((resolve, reject) => {
    server.stdout.once('data', (d) => resolve(String(d).trim().split('\n')[0]));
    server.once('exit', (code) => reject(new Error(`dipolar view exited ${code}`)));
  });
  return { server, link };
}

// Headless Chromium with WebGPU on SwiftShader. Playwright gives it a fresh temporary
// profile; the machine has no network.
export function launch() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--enable-unsafe-webgpu', '--use-webgpu-adapter=swiftshader', '--enable-features=Vulkan',
      '--use-vulkan=swiftshader', '--use-angle=vulkan', '--disable-background-networking', '--disable-component-update',
      '--disable-sync', '--no-first-run'],
  });
}
