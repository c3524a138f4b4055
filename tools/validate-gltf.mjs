// Validates a .glb/.gltf with Khronos glTF-Validator and prints its report as JSON.
// Usage: node tools/validate-gltf.mjs FILE  (exit code 0; the caller reads the counts).
import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
const require = createRequire(import.meta.url);
const validator = require('gltf-validator');
const file = process.argv[2];
const data = new Uint8Array(readFileSync(file));
const report = await validator.validateBytes(data, {
  uri: file,
  maxIssues: 100,
  externalResourceFunction: (uri) =>
    new Promise((resolve, reject) => {
      try {
        resolve(new Uint8Array(readFileSync(new URL(uri, 'file://' + file))));
      } catch (e) {
        reject(e.toString());
      }
    }),
});
console.log(JSON.stringify(report));
