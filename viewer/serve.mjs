#!/usr/bin/env node
// Side-by-side viewer of a skinned glTF and its LOD (any tool's), animating in sync.
//
//   node viewer/serve.mjs ORIG.glb LOD.glb [--port 8080]
//       serves the viewer on http://127.0.0.1:PORT/ (open it in a browser; Ctrl-C stops)
//   node viewer/serve.mjs ORIG.glb LOD.glb --screenshot out.png [--time 0.5] [--clip N]
//       [--size 1280x640]: renders one frame in headless Chromium (/usr/bin/chromium, or
//       $CHROMIUM), writes the PNG and prints the viewer's state as JSON
//
// Install once: viewer/install.sh (three.js and playwright-core, pinned by
// viewer/package-lock.json). Files are served from their own folders, so a .gltf with
// external buffers and textures works. Nothing is fetched from the network.
import http from 'node:http';
import { existsSync, statSync } from 'node:fs';
import path from 'node:path';
import {
  CHROMIUM_FLAGS, VIEWER_DIR as HERE, allowOnlyLocal, installed, requestPath, requireInstalled, send404, serveShared,
  serveUnder,
} from './local_web.mjs';

function die(msg, code = 2) {
  console.error(`serve.mjs: ${msg}`);
  process.exit(code);
}

const args = process.argv.slice(2);
const files = [];
const opt = { port: 8080, screenshot: null, time: 0, clip: 0, size: [1280, 640] };
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  const next = () => { if (i + 1 >= args.length) die(`${a} needs a value`); return args[++i]; };
  if (a === '--port') opt.port = Number(next());
  else if (a === '--screenshot') opt.screenshot = path.resolve(next());
  else if (a === '--time') opt.time = Number(next());
  else if (a === '--clip') opt.clip = Number(next());
  else if (a === '--size') opt.size = next().split('x').map(Number);
  else if (a === '-h' || a === '--help') { console.log(readHelp()); process.exit(0); }
  else if (a.startsWith('--')) die(`unknown option ${a} (see --help)`);
  else files.push(path.resolve(a));
}
function readHelp() {
  return 'usage: node viewer/serve.mjs ORIG LOD [--port N] [--screenshot PNG [--time S] [--clip N] [--size WxH]]';
}
if (files.length !== 2) die(`give two files, the original and its LOD (got ${files.length}); ${readHelp()}`);
for (const f of files) if (!existsSync(f) || !statSync(f).isFile()) die(`no such file: ${f}`);
if (!(opt.port >= 0) || !(opt.time >= 0) || !(opt.clip >= 0) || opt.size.some((v) => !(v > 0))) die('bad --port/--time/--clip/--size');
if (!installed('three')) die('three.js is not installed: run viewer/install.sh first');

const server = http.createServer((req, res) => {
  const p = requestPath(req);
  if (p === null) return send404(res);
  let m;
  if (p === '/' || p === '/index.html') return serveUnder(HERE, 'index.html', res);
  if (p === '/viewer.mjs') return serveUnder(HERE, 'viewer.mjs', res);
  if (serveShared(p, res)) return;
  if ((m = /^\/files\/([01])\/(.+)$/.exec(p))) return serveUnder(path.dirname(files[Number(m[1])]), m[2], res);
  return send404(res);
});
server.listen(opt.screenshot ? 0 : opt.port, '127.0.0.1', async () => {
  const port = server.address().port;
  const q = files.map((f, i) => `${'ab'[i]}=${encodeURIComponent(`/files/${i}/${path.basename(f)}`)}`).join('&');
  const page = `http://127.0.0.1:${port}/?${q}`;
  if (!opt.screenshot) {
    console.log(`skinlod viewer: ${page}\n  left: ${files[0]}\n  right: ${files[1]}\n(Ctrl-C to stop)`);
    return;
  }
  try {
    console.log(JSON.stringify(await screenshot(page)));
    server.close();
  } catch (e) {
    console.error(`serve.mjs: ${e.message || e}`);
    process.exit(1);
  }
});

async function screenshot(page) {
  const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
  if (!existsSync(executablePath)) throw new Error(`${executablePath} not found (Debian: apt-get install chromium)`);
  if (!installed('playwright-core')) throw new Error('playwright-core is not installed: run viewer/install.sh first');
  const { chromium } = requireInstalled('playwright-core');
  const browser = await chromium.launch({ executablePath, args: CHROMIUM_FLAGS });
  try {
    const tab = await browser.newPage({ viewport: { width: opt.size[0], height: opt.size[1] } });
    const errors = [];
    tab.on('pageerror', (e) => errors.push(String(e)));
    await allowOnlyLocal(tab, new URL(page).origin);
    await tab.goto(page);
    await tab.waitForFunction(() => window.viewerState && (window.viewerState().ready || window.viewerState().error), null, { timeout: 120000 });
    let state = await tab.evaluate(() => window.viewerState());
    if (state.error) throw new Error(`viewer: ${state.error}`);
    if (state.clips.length) {
      if (opt.clip >= state.clips.length) throw new Error(`--clip ${opt.clip}: the original has ${state.clips.length} clip(s)`);
      await tab.evaluate((c) => window.viewerSetClip(c), opt.clip);
    }
    state = await tab.evaluate((t) => window.viewerSetTime(t), opt.time);
    await tab.screenshot({ path: opt.screenshot });
    if (errors.length) throw new Error(`page errors: ${errors.join('; ')}`);
    return { ...state, screenshot: opt.screenshot };
  } finally {
    await browser.close();
  }
}
