// What the viewer and tests/external/three_load.mjs share on the Node side: where three.js and
// playwright-core are installed, Chromium flags for a headless, offline browser, serving files
// from a folder on 127.0.0.1, and keeping the browser's requests on that server. (What they
// share inside the page is scene_tools.mjs.) No side effects on import.
import { createReadStream, existsSync, statSync } from 'node:fs';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

export const VIEWER_DIR = path.dirname(fileURLToPath(import.meta.url));
// One install of the pinned three.js and playwright-core (viewer/package-lock.json) serves the
// viewer and tests/external alike, so the two cannot test against different versions.
export const NODE_MODULES = path.join(VIEWER_DIR, 'node_modules');
// three.js's package exports do not include package.json, so it is found by path.
export const THREE_DIR = path.join(NODE_MODULES, 'three');

/** Whether viewer/node_modules holds `name` (three is checked by the file the pages import). */
export function installed(name) {
  const marker = name === 'three' ? path.join('build', 'three.module.js') : 'package.json';
  return existsSync(path.join(NODE_MODULES, name, marker));
}

/** `require(name)` from viewer/node_modules, whoever imports this module. */
export function requireInstalled(name) {
  return createRequire(path.join(VIEWER_DIR, 'package.json'))(name);
}

/** Headless Chromium on SwiftShader (no GPU) with every network service of its own off. */
export const CHROMIUM_FLAGS = [
  '--headless', '--no-sandbox', '--disable-gpu',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
  '--no-first-run', '--disable-quic',
  // WebGL on SwiftShader (software); newer Chromium needs the explicit opt-in.
  '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
  // Belt and braces against any network access from the browser itself.
  '--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1',
  '--proxy-server=127.0.0.1:9', // loopback is implicitly bypassed; everything else goes nowhere
  '--disable-domain-reliability', '--disable-breakpad', '--disable-crash-reporter',
  '--disable-default-apps', '--disable-extensions', '--no-default-browser-check',
  '--metrics-recording-only', '--safebrowsing-disable-auto-update', '--password-store=basic',
];

export const MIME = {
  '.html': 'text/html; charset=utf-8', '.js': 'text/javascript; charset=utf-8', '.mjs': 'text/javascript; charset=utf-8',
  '.json': 'application/json', '.gltf': 'model/gltf+json', '.glb': 'model/gltf-binary', '.bin': 'application/octet-stream',
  '.png': 'image/png', '.jpg': 'image/jpeg', '.jpeg': 'image/jpeg', '.webp': 'image/webp', '.ktx2': 'image/ktx2',
  '.wasm': 'application/wasm',
};

export function send404(res) { res.writeHead(404, { 'content-type': 'text/plain' }); res.end('not found'); }

/** Sends `rel` from under `root`; anything that resolves outside it, or is no file, is a 404. */
export function serveUnder(root, rel, res) {
  const p = path.resolve(root, rel);
  if (p !== root && !p.startsWith(root + path.sep)) return send404(res);
  let st;
  try { st = statSync(p); } catch { return send404(res); }
  if (!st.isFile()) return send404(res);
  res.writeHead(200, {
    'content-type': MIME[path.extname(p).toLowerCase()] || 'application/octet-stream',
    'content-length': st.size, 'cache-control': 'no-store',
  });
  createReadStream(p).pipe(res);
}

/** The request's path, or null when it is not valid percent-encoding. */
export function requestPath(req) {
  try { return decodeURIComponent(new URL(req.url, 'http://x').pathname); } catch { return null; }
}

/** Serves what every page here loads: three.js under /three/ and /scene_tools.mjs. False for any other path. */
export function serveShared(p, res) {
  const m = /^\/three\/(.+)$/.exec(p);
  if (m) serveUnder(THREE_DIR, m[1], res);
  else if (p === '/scene_tools.mjs') serveUnder(VIEWER_DIR, 'scene_tools.mjs', res);
  else return false;
  return true;
}

/**
 * Lets a Playwright page or context load only from `origin` (our own server) and the data:/blob:
 * URLs the page makes itself; anything else is aborted and its URL pushed onto `blocked`, so a
 * model that refers to the network fails here instead of depending on it. Other ports on
 * 127.0.0.1 are blocked too: they are someone else's server.
 */
export async function allowOnlyLocal(target, origin, blocked = []) {
  await target.route('**/*', (route) => {
    const url = route.request().url();
    if (url.startsWith(origin + '/') || url.startsWith('data:') || url.startsWith('blob:')) return route.continue();
    blocked.push(url);
    return route.abort('blockedbyclient');
  });
  return blocked;
}
