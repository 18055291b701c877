// Runs in the page, for the viewer (viewer.mjs) and the three.js check
// (tests/external/three_load.mjs): one way to count, frame and "did it draw" a loaded glTF, so
// the two cannot drift apart. 'three' comes from the page's import map; both servers serve
// this file at /scene_tools.mjs (local_web.mjs, serveShared).
import * as THREE from 'three';

/** Triangles one object draws: 0 unless it is a triangle mesh. */
export function meshTriangles(o) {
  if (!o.isMesh || !o.geometry || o.isPoints || o.isLine) return 0;
  const g = o.geometry;
  const n = g.index ? g.index.count : (g.attributes.position ? g.attributes.position.count : 0);
  return Math.floor(n / 3);
}

/** Meshes and their triangles in `scene`, and the skinned ones among them. */
export function countMeshes(scene) {
  const out = { meshes: 0, triangles: 0, skinned: [], skinnedTriangles: 0 };
  scene.traverse((o) => {
    if (!o.isMesh || !o.geometry) return;
    const t = meshTriangles(o);
    out.meshes++;
    out.triangles += t;
    if (o.isSkinnedMesh) { out.skinned.push(o); out.skinnedTriangles += t; }
  });
  return out;
}

/**
 * Box, centre and radius of the skinned meshes as posed now (call it before any clip plays,
 * to frame the rest pose); of the whole scene when nothing is skinned. Framing on the skinned
 * meshes keeps unskinned props (a ground plane, say) from shrinking the character in view.
 */
export function bounds(scene) {
  scene.updateMatrixWorld(true);
  const box = new THREE.Box3();
  scene.traverse((o) => {
    if (o.isSkinnedMesh) { o.computeBoundingBox(); box.union(o.boundingBox.clone().applyMatrix4(o.matrixWorld)); }
  });
  if (box.isEmpty()) box.setFromObject(scene);
  const size = box.getSize(new THREE.Vector3()), centre = box.getCenter(new THREE.Vector3());
  return { box, size, centre, radius: Math.max(size.length() / 2, 1e-6) };
}

/**
 * A camera `offset` radii from the centre, looking at it. Near and far are tied to the radius
 * so that models in millimetres and in kilometres both avoid clipping and depth fighting.
 */
export function framingCamera({ centre, radius }, fov, offset) {
  const camera = new THREE.PerspectiveCamera(fov, 1, radius / 100, radius * 100);
  camera.position.copy(centre).add(new THREE.Vector3(...offset).multiplyScalar(radius));
  camera.lookAt(centre);
  return camera;
}

/**
 * Share of the drawing buffer's pixels, per vertical strip (`strips` equal ones, left to right),
 * whose RGB differs from `background` (bytes as the canvas holds them) by more than `tolerance`
 * in sum. Needs preserveDrawingBuffer (or the same task as the render).
 */
export function coverage(gl, background, tolerance, strips = 1) {
  const [w, h] = [gl.drawingBufferWidth, gl.drawingBufferHeight];
  const px = new Uint8Array(w * h * 4);
  gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
  const lit = new Array(strips).fill(0);
  for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
    const i = 4 * (y * w + x);
    const d = Math.abs(px[i] - background[0]) + Math.abs(px[i + 1] - background[1]) + Math.abs(px[i + 2] - background[2]);
    if (d > tolerance) lit[Math.floor((x * strips) / w)]++;
  }
  return lit.map((n) => +(n / ((w * h) / strips)).toFixed(4));
}
