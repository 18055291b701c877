// Shared helpers for the tests/external scripts.
// gltf-validator lives in ./.node/node_modules (installed by setup.sh), not in a
// node_modules beside the scripts, so it is resolved through createRequire. three.js and
// playwright-core are the viewer's install (viewer/local_web.mjs resolves them).
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

export const HERE = path.dirname(fileURLToPath(import.meta.url));
export const NODE_DIR = path.join(HERE, '.node');
export const NODE_MODULES = path.join(NODE_DIR, 'node_modules');

export function requireInstalled(name) {
  if (!existsSync(path.join(NODE_MODULES, name, 'package.json'))) {
    console.error(`error: npm package '${name}' not found in ${NODE_MODULES}; run tests/external/setup.sh first`);
    process.exit(2);
  }
  return createRequire(path.join(NODE_DIR, 'package.json'))(name);
}
