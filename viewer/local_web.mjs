// What the viewer and tests/external/three_load.mjs share: Chromium flags for a headless,
// offline browser, and serving files from a folder on 127.0.0.1. No side effects on import.
import { createReadStream, statSync } from 'node:fs';
import path from 'node:path';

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
