// A rigged sculptor GLB in three.js (GLTFLoader) in headless chromium, driven by playwright-core:
// for each CASE (a parameter set and the model's forward pass at it, `sculptor forward`), the
// page sets the morph weights, joints and bones from the parameters (web/src/sculptor_rig.mjs),
// skins every vertex on the CPU with three's SkinnedMesh.getVertexPosition (morph targets, then
// the bones) and the difference to the forward pass is measured in model millimetres.
//   node web/tests/rig_threejs.mjs --glb head.glb --tolerance-mm 0.01 \
//        --case P.json:P.npz [--case Q.json:Q.npz ...] [--chromium /usr/bin/chromium]
// Exits 0 when every case is within the tolerance and the page logged no errors, 1 otherwise.
import { readFile } from 'node:fs/promises';
import { dirname, extname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const repo = resolve(dirname(fileURLToPath(import.meta.url)), '..', '..');
const args = process.argv.slice(2);
const opt = { cases: [], tolerance: 0.01, chromium: process.env.CHROMIUM ?? '/usr/bin/chromium' };
for (let i = 0; i < args.length; i += 2) {
  if (args[i] === '--glb') opt.glb = resolve(args[i + 1]);
  else if (args[i] === '--case') opt.cases.push(args[i + 1].split(':').map((p) => resolve(p)));
  else if (args[i] === '--tolerance-mm') opt.tolerance = Number(args[i + 1]);
  else if (args[i] === '--chromium') opt.chromium = args[i + 1];
  else throw new Error(`unknown argument ${args[i]}`);
}
if (!opt.glb || opt.cases.length === 0) throw new Error('usage: --glb FILE --case PARAMS.json:FORWARD.npz ...');

// One float32 array of an uncompressed .npz (zip "stored", as `sculptor forward` writes it).
function npzArray(bytes, key) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  let eocd = bytes.length - 22;
  while (eocd >= 0 && dv.getUint32(eocd, true) !== 0x06054b50) --eocd;
  if (eocd < 0) throw new Error('npz: no zip end record');
  let at = dv.getUint32(eocd + 16, true);
  const entries = dv.getUint16(eocd + 10, true);
  for (let e = 0; e < entries; ++e) {
    const method = dv.getUint16(at + 10, true), size = dv.getUint32(at + 20, true);
    const nameLen = dv.getUint16(at + 28, true), extraLen = dv.getUint16(at + 30, true);
    const commentLen = dv.getUint16(at + 32, true), local = dv.getUint32(at + 42, true);
    const name = new TextDecoder().decode(bytes.subarray(at + 46, at + 46 + nameLen));
    at += 46 + nameLen + extraLen + commentLen;
    if (name !== `${key}.npy`) continue;
    if (method !== 0) throw new Error(`npz: ${name} is compressed; write it with compress=false`);
    const data = local + 30 + dv.getUint16(local + 26, true) + dv.getUint16(local + 28, true);
    const major = bytes[data + 6];
    const headerLen = major === 1 ? dv.getUint16(data + 8, true) : dv.getUint32(data + 8, true);
    const headerStart = data + (major === 1 ? 10 : 12);
    const header = new TextDecoder().decode(bytes.subarray(headerStart, headerStart + headerLen));
    if (!header.includes("'<f4'")) throw new Error(`npz: ${name} is not little-endian float32: ${header}`);
    const start = headerStart + headerLen;
    const n = (size - (start - data)) / 4;
    return new Float32Array(bytes.slice(start, start + 4 * n).buffer);
  }
  throw new Error(`npz: no array '${key}'`);
}

const types = { '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.glb': 'model/gltf-binary' };
const page_html = `<!doctype html><html><head><meta charset="utf-8">
<script type="importmap">{"imports": {"three": "/web/node_modules/three/build/three.module.js",
  "three/addons/": "/web/node_modules/three/examples/jsm/"}}</script></head><body>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { applySculptorParams, findSculptorRig } from '/web/src/sculptor_rig.mjs';
const gltf = await new GLTFLoader().loadAsync('/case/head.glb');
window.skin = (params, moveJoints) => {
  applySculptorParams(THREE, gltf.scene, params, { moveJoints });
  gltf.scene.updateMatrixWorld(true);
  const { meshes } = findSculptorRig(gltf.scene);
  const out = [];
  const v = new THREE.Vector3();
  for (const mesh of meshes) {
    for (let i = 0; i < mesh.geometry.attributes.position.count; ++i) {
      mesh.getVertexPosition(i, v);
      v.applyMatrix4(mesh.matrixWorld);
      out.push(v.x * 1000, v.y * 1000, v.z * 1000);  // model millimetres
    }
  }
  const targets = Object.keys(meshes[0].morphTargetDictionary).length;
  return { positions: out, parts: meshes.map((m) => m.name), targets,
           textured: meshes.some((m) => m.material.map !== null) };
};
window.ready = true;
</script></body></html>`;

const browser = await chromium.launch({
  executablePath: opt.chromium, headless: true,
  args: ['--headless=new', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--no-sandbox'],
});
let failed = false;
try {
  const page = await browser.newPage();
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.route('http://sculptor.test/**', async (route) => {
    const path = new URL(route.request().url()).pathname;
    try {
      if (path === '/index.html') return route.fulfill({ body: page_html, contentType: 'text/html' });
      const file = path === '/case/head.glb' ? opt.glb : join(repo, path);
      if (!file.startsWith(repo) && file !== opt.glb) return route.fulfill({ status: 403 });
      const body = await readFile(file);
      return route.fulfill({ body, contentType: types[extname(file)] ?? 'application/octet-stream' });
    } catch {
      return route.fulfill({ status: 404 });
    }
  });
  await page.goto('http://sculptor.test/index.html');
  await page.waitForFunction(() => window.ready === true, null, { timeout: 60000 });
  for (const [paramsPath, npzPath] of opt.cases) {
    let params = JSON.parse(await readFile(paramsPath, 'utf8'));
    if (Array.isArray(params)) params = params[0];
    const expected = npzArray(new Uint8Array(await readFile(npzPath)), 'vertices');
    const difference = (positions) => {
      if (positions.length !== expected.length)
        throw new Error(`${paramsPath}: three.js has ${positions.length / 3} vertices, forward ${expected.length / 3}`);
      let max = 0, at = 0;
      for (let i = 0; i < expected.length; ++i) {
        const d = Math.abs(positions[i] - expected[i]);
        if (d > max) { max = d; at = Math.floor(i / 3); }
      }
      return { max, at };
    };
    // The control first: with the joints left where the file has them, a changed shape must show.
    const control = difference((await page.evaluate(([p]) => window.skin(p, false), [params])).positions);
    const got = await page.evaluate(([p]) => window.skin(p, true), [params]);
    const { max, at } = difference(got.positions);
    const ok = max <= opt.tolerance;
    failed ||= !ok;
    console.log(`${ok ? 'PASS' : 'FAIL'} ${paramsPath}: max |three.js - forward| = ${max.toExponential(3)} mm ` +
                `(vertex ${at}; tolerance ${opt.tolerance} mm; ${expected.length / 3} vertices, ` +
                `${got.parts.length} parts, ${got.targets} morph targets, textured ${got.textured}); ` +
                `control without moving the joints: ${control.max.toExponential(3)} mm`);
  }
  if (errors.length) {
    failed = true;
    console.log(`FAIL page errors:\n  ${errors.join('\n  ')}`);
  }
} finally {
  await browser.close();
}
process.exit(failed ? 1 : 0);
