#!/usr/bin/env node
// Load glTF/GLB files with three.js GLTFLoader inside headless Debian Chromium.
//
//   node three_load.mjs FILE... [--frames N] [--timeout SECONDS] [--screenshot DIR]
//
// Serves three.js (from viewer/node_modules) and each file's folder from a local HTTP
// server on 127.0.0.1 (ephemeral port); an import map maps 'three' and 'three/addons/'.
// For each file, in a fresh page: GLTFLoader.loadAsync, count SkinnedMesh / triangles /
// bones / animations, play the first animation for N frames with an AnimationMixer and
// render each frame with WebGLRenderer (SwiftShader; no GPU). Prints ONE JSON LINE per file.
//
// Exit 1 if any file fails to load, has 0 SkinnedMesh, throws while animating/rendering
// (page errors, WebGL errors, non-finite bone matrices), draws no pixel in the last frame
// (coverage 0), or makes three.js print a console warning or error. Exit 2 on usage/setup
// problems.
//
// Chromium gets no network: flags turn off its background services, a host-resolver rule
// makes every name except 127.0.0.1 unresolvable, a proxy that does not exist catches
// anything else, and requests leaving the local origin are aborted (and reported).
import http from 'node:http';
import { existsSync, mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import os from 'node:os';
import { spawnSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';
import path from 'node:path';
import {
  CHROMIUM_FLAGS, MIME, NODE_MODULES, allowOnlyLocal, installed, requestPath, requireInstalled, send404, serveShared,
  serveUnder,
} from '../../viewer/local_web.mjs';

const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

function usage(msg) {
  if (msg) console.error(`error: ${msg}`);
  console.error('usage: three_load.mjs FILE... [--frames N] [--timeout SECONDS] [--screenshot DIR]');
  process.exit(2);
}

const args = process.argv.slice(2);
const files = [];
let frames = 8;
let timeoutS = 120;
let shotDir = null;
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === '--frames') frames = Number(args[++i]);
  else if (a === '--timeout') timeoutS = Number(args[++i]);
  else if (a === '--screenshot') shotDir = args[++i];
  else if (a === '-h' || a === '--help') usage();
  else if (a.startsWith('--')) usage(`unknown option ${a}`);
  else files.push(a);
}
if (!files.length) usage('no input file');
if (!(frames >= 1) || !(timeoutS > 0)) usage('bad --frames/--timeout');
if (!existsSync(CHROMIUM)) {
  console.error(`error: ${CHROMIUM} not found; run tests/external/setup.sh (installs Debian's chromium)`);
  process.exit(2);
}
// Strongest guard: re-run this script inside a fresh network namespace that has only a
// loopback interface (unshare -n; needs root or user namespaces). Then Chromium has no
// route anywhere but 127.0.0.1. SKINLOD_NETNS=auto (default) uses it when it works,
// =1 requires it, =0 turns it off. Without it the flags and request routing below apply.
const NETNS_MODE = process.env.SKINLOD_NETNS ?? 'auto';
const IN_NETNS = process.env.SKINLOD_NETNS_INNER === '1';
if (!IN_NETNS && NETNS_MODE !== '0') {
  const ip = ['/usr/sbin/ip', '/sbin/ip', '/usr/bin/ip', '/bin/ip'].find((p) => existsSync(p));
  const probe = ip ? spawnSync('unshare', ['-n', ip, 'link', 'set', 'lo', 'up'], { stdio: 'ignore' }) : null;
  if (probe && probe.status === 0) {
    const inner = spawnSync('unshare', ['-n', 'sh', '-c', `"${ip}" link set lo up && exec "$0" "$@"`,
      process.execPath, fileURLToPath(import.meta.url), ...args],
    { stdio: 'inherit', env: { ...process.env, SKINLOD_NETNS_INNER: '1' } });
    process.exit(inner.status ?? 2);
  }
  if (NETNS_MODE === '1') {
    console.error('error: SKINLOD_NETNS=1 but `unshare -n` (with `ip link set lo up`) does not work here');
    process.exit(2);
  }
  console.error('three_load: note: no network namespace available (unshare -n); relying on Chromium flags + request blocking');
}
for (const name of ['three', 'playwright-core']) {
  if (!installed(name)) {
    console.error(`error: npm package '${name}' not found in ${NODE_MODULES}; run tests/external/setup.sh first`);
    process.exit(2);
  }
}
const { chromium } = requireInstalled('playwright-core');

// ------------------------------------------------------------------ HTTP server
const roots = files.map((f) => path.dirname(path.resolve(f))); // /f/<i>/... -> roots[i]

const PAGE = `<!doctype html><html><head><meta charset="utf-8">
<script type="importmap">{"imports":{"three":"/three/build/three.module.js","three/addons/":"/three/examples/jsm/"}}</script>
</head><body style="margin:0;background:#000"><canvas id="c" width="256" height="256"></canvas>
<script type="module">
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { bounds, countMeshes, coverage, framingCamera } from '/scene_tools.mjs';

window.runOne = async (url, frames) => {
  const out = { warnings: [] };
  const t0 = performance.now();
  const gltf = await new GLTFLoader().loadAsync(url);
  out.loadMs = Math.round(performance.now() - t0);
  const scene = gltf.scene || gltf.scenes[0];
  const { meshes, triangles, skinned, skinnedTriangles } = countMeshes(scene);
  const boneSet = new Set(), skeletons = new Set();
  let boneNodes = 0;
  scene.traverse((o) => { if (o.isBone) boneNodes++; });
  for (const o of skinned) {
    skeletons.add(o.skeleton);
    for (const b of o.skeleton.bones) boneSet.add(b);
    if (!o.geometry.attributes.skinIndex || !o.geometry.attributes.skinWeight)
      out.warnings.push('SkinnedMesh without skinIndex/skinWeight: ' + o.name);
  }
  Object.assign(out, {
    skinnedMeshes: skinned.length, skinnedTriangles, meshes, triangles,
    bones: boneSet.size, boneNodes, skeletons: skeletons.size,
    animations: gltf.animations.length,
    animationNames: gltf.animations.map((a) => a.name),
  });

  const canvas = document.getElementById('c');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setSize(256, 256, false);
  const gl = renderer.getContext();
  const dbg = gl.getExtension('WEBGL_debug_renderer_info');
  out.webgl = dbg ? gl.getParameter(dbg.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  renderer.debug.checkShaderErrors = true;

  const extent = bounds(scene);
  const camera = framingCamera(extent, 45, [0, 0, 2.6]);
  scene.add(new THREE.AmbientLight(0xffffff, 1.5));
  const sun = new THREE.DirectionalLight(0xffffff, 2); sun.position.set(1, 2, 3); scene.add(sun);
  out.restSize = extent.size.toArray().map((v) => +v.toPrecision(4));

  const mixer = new THREE.AnimationMixer(scene);
  let clip = null;
  if (gltf.animations.length) {
    clip = gltf.animations[0];
    mixer.clipAction(clip).play();
  }
  const dt = clip && clip.duration > 0 ? clip.duration / frames : 1 / 30;
  out.frames = 0;
  for (let i = 0; i < frames; i++) {
    if (clip) mixer.update(dt);
    renderer.render(scene, camera);
    const err = gl.getError();
    if (err !== gl.NO_ERROR) throw new Error('WebGL error 0x' + err.toString(16) + ' at frame ' + i);
    out.frames++;
  }
  out.animationPlayed = clip ? (clip.name || '(unnamed)') : null;
  out.animationDuration = clip ? +clip.duration.toFixed(3) : null;
  for (const m of skinned) {
    const bm = m.skeleton.boneMatrices;
    for (let i = 0; i < bm.length; i++) if (!Number.isFinite(bm[i])) throw new Error('non-finite bone matrix in ' + m.name);
  }
  // Rough "did it draw anything" measure: fraction of non-black pixels in the last frame
  // (the renderer clears to black).
  out.coverage = coverage(gl, [0, 0, 0], 0)[0];
  const info = renderer.info;
  out.drawCalls = info.render.calls;
  out.renderedTriangles = info.render.triangles;
  renderer.dispose();
  return out;
};
window.__ready = true;
</script></body></html>`;

const server = http.createServer((req, res) => {
  const u = requestPath(req);
  if (u === null) return send404(res);
  if (u === '/' || u === '/index.html') {
    res.writeHead(200, { 'content-type': MIME['.html'], 'cache-control': 'no-store' });
    return res.end(PAGE);
  }
  if (u === '/favicon.ico') { res.writeHead(204); return res.end(); }
  if (serveShared(u, res)) return;
  let m;
  if ((m = u.match(/^\/f\/(\d+)\/(.+)$/)) && roots[+m[1]]) return serveUnder(roots[+m[1]], m[2], res);
  return send404(res);
});
await new Promise((r) => server.listen(0, '127.0.0.1', r));
const ORIGIN = `http://127.0.0.1:${server.address().port}`;

// ------------------------------------------------------------------ browser
const profile = mkdtempSync(path.join(os.tmpdir(), 'skinlod-chromium-'));
let context;
try {
  // launchPersistentContext = a fresh --user-data-dir we own (removed at the end).
  context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: CHROMIUM_FLAGS,
    viewport: { width: 256, height: 256 }, timeout: 60_000,
  });
} catch (e) {
  console.error(`error: could not start ${CHROMIUM}: ${e.message.split('\n')[0]}`);
  server.close();
  rmSync(profile, { recursive: true, force: true });
  process.exit(2);
}
const blocked = await allowOnlyLocal(context, ORIGIN);
if (shotDir) mkdirSync(shotDir, { recursive: true });

// The console's warnings and errors that are about the model: the page's own noise (the
// favicon request, Chromium's note that reading pixels back stalls the GPU) is dropped.
const loaderConsole = (msgs) => msgs.filter((m) => !/favicon|GPU stall due to ReadPixels/.test(m));

let failed = false;
for (let i = 0; i < files.length; i++) {
  const file = files[i];
  const t0 = Date.now();
  const rec = { file, ok: false, netns: IN_NETNS };
  const pageErrors = [], consoleMsgs = [];
  const page = await context.newPage();
  page.on('pageerror', (e) => pageErrors.push(String(e.message || e)));
  page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') consoleMsgs.push(`${m.type()}: ${m.text()}`); });
  page.on('crash', () => pageErrors.push('page crashed'));
  try {
    if (!existsSync(file)) throw new Error('file not found');
    await page.goto(`${ORIGIN}/index.html`, { timeout: timeoutS * 1000 });
    await page.waitForFunction(() => window.__ready === true, null, { timeout: timeoutS * 1000 });
    const url = `${ORIGIN}/f/${i}/${encodeURIComponent(path.basename(file))}`;
    const r = await Promise.race([
      page.evaluate(([u, n]) => window.runOne(u, n), [url, frames]),
      new Promise((_, rej) => setTimeout(() => rej(new Error(`timeout after ${timeoutS}s`)), timeoutS * 1000)),
    ]);
    Object.assign(rec, r);
    if (shotDir) await page.screenshot({ path: path.join(shotDir, `${i}-${path.basename(file)}.png`) });
    const problems = [];
    if (rec.skinnedMeshes === 0) problems.push('no SkinnedMesh in the loaded scene');
    if (pageErrors.length) problems.push(`page error(s): ${pageErrors.join(' | ')}`);
    // A model can load and animate yet draw nothing (geometry lost, skinning collapsed to
    // a point, every material transparent): the frame stays black.
    if (!(rec.coverage > 0)) problems.push(`nothing drawn: coverage ${rec.coverage} of the frame`);
    // Loader and renderer warnings (unsupported extension, bad accessor, shader trouble)
    // fail: none of the shared originals prints one, so any is news about our output.
    const warned = loaderConsole(consoleMsgs);
    if (warned.length) problems.push(`${warned.length} console warning(s)/error(s): ${warned.slice(0, 3).join(' | ')}`);
    rec.ok = problems.length === 0;
    if (problems.length) rec.error = problems.join('; ');
  } catch (e) {
    rec.error = String(e && e.message ? e.message : e).split('\n')[0];
    if (pageErrors.length) rec.error += ` | page error(s): ${pageErrors.join(' | ')}`;
  }
  rec.console = loaderConsole(consoleMsgs).slice(0, 20);
  rec.ms = Date.now() - t0;
  if (!rec.ok) failed = true;
  console.log(JSON.stringify(rec));
  await page.close();
}
await context.close();
server.close();
rmSync(profile, { recursive: true, force: true });
if (blocked.length) {
  console.error(`three_load: blocked ${blocked.length} non-local request(s): ${[...new Set(blocked)].slice(0, 5).join(' ')}`);
  failed = true;
}
process.exit(failed ? 1 : 0);
