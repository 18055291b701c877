// The original (left) and its LOD (right), each posed by its own skin and clips, at the same
// clip and time, seen through one camera: differences that only show in motion (elbows,
// knees, shoulders) are side by side. Query: ?a=URL&b=URL (serve.mjs sets them).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const params = new URLSearchParams(location.search);
const urls = [params.get('a'), params.get('b')];
const $ = (id) => document.getElementById(id);
const state = { ready: false, error: null, files: urls, triangles: [], skinnedMeshes: [], clips: [], clip: null, time: 0 };
window.viewerState = () => JSON.parse(JSON.stringify(state));

function triangles(scene) {
  let n = 0, skinned = 0;
  scene.traverse((o) => {
    if (o.isMesh && o.geometry && !o.isPoints && !o.isLine) {
      const g = o.geometry;
      n += Math.floor((g.index ? g.index.count : g.attributes.position.count) / 3);
      if (o.isSkinnedMesh) skinned++;
    }
  });
  return [n, skinned];
}

function setup(gltf) {
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 2.5);
  sun.position.set(1, 2, 3);
  scene.add(sun);
  return { gltf, scene, mixer: new THREE.AnimationMixer(gltf.scene), action: null };
}

function frame(scene) {
  scene.updateMatrixWorld(true);
  const box = new THREE.Box3();
  scene.traverse((o) => {
    if (o.isSkinnedMesh) { o.computeBoundingBox(); box.union(o.boundingBox.clone().applyMatrix4(o.matrixWorld)); }
  });
  if (box.isEmpty()) box.setFromObject(scene);
  return box;
}

async function main() {
  if (!urls[0] || !urls[1]) throw new Error('give two files: ?a=ORIGINAL&b=LOD');
  const loader = new GLTFLoader();
  const names = urls.map((u) => decodeURIComponent(u.split('/').pop()));
  const load = (u, i) => loader.loadAsync(u).catch((e) => {
    throw new Error(`${i ? 'LOD' : 'original'} ${names[i]}: ${e && e.message || e}`);
  });
  const models = (await Promise.all(urls.map(load))).map(setup);
  for (const [i, m] of models.entries()) {
    const [tris, skinned] = triangles(m.scene);
    state.triangles.push(tris);
    state.skinnedMeshes.push(skinned);
    $(i ? 'lb' : 'la').textContent = `${i ? 'LOD' : 'original'}: ${names[i]}\n${tris.toLocaleString()} triangles, ${skinned} skinned meshes`;
  }
  // Clips of the original; the LOD's clip of the same name (else the same index) plays along.
  const clips = models[0].gltf.animations;
  state.clips = clips.map((c, i) => c.name || `clip ${i}`);
  const select = $('clip');
  state.clips.forEach((n, i) => select.add(new Option(n, i)));
  if (!clips.length) select.add(new Option('(no clips: rest pose)', -1));

  const canvas = $('c');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setScissorTest(true);
  const box = frame(models[0].scene);
  const size = box.getSize(new THREE.Vector3()), centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(size.length() / 2, 1e-6);
  const camera = new THREE.PerspectiveCamera(40, 1, radius / 100, radius * 100);
  // Far enough that the whole bind-pose box fits a half-width viewport, with room to move.
  camera.position.copy(centre).add(new THREE.Vector3(0, radius * 0.4, radius * 3.2));
  const controls = new OrbitControls(camera, canvas);
  controls.target.copy(centre);
  controls.update();

  let duration = 0;
  function choose(i) {
    state.clip = i >= 0 ? state.clips[i] : null;
    duration = 0;
    for (const m of models) {
      m.mixer.stopAllAction();
      const own = m.gltf.animations;
      const c = i < 0 ? null : (own.find((x) => x.name && x.name === clips[i].name) || own[i] || null);
      m.action = c ? m.mixer.clipAction(c).play() : null;
      if (c) duration = Math.max(duration, c.duration);
    }
    $('time').max = String(duration || 1);
    setTime(0);
  }
  function setTime(t) {
    state.time = duration ? t % duration : 0;
    for (const m of models) m.mixer.setTime(state.time);
    $('time').value = String(state.time);
    $('clock').textContent = `${state.time.toFixed(2)} s`;
  }
  // Share of each half's pixels that are not background: a check that both models drew.
  function coverage() {
    const gl = renderer.getContext();
    const [w, h] = [gl.drawingBufferWidth, gl.drawingBufferHeight];
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const ref = [0x2a, 0x2d, 0x30]; // the clear colour as the canvas holds it (sRGB bytes)
    const lit = [0, 0];
    for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
      const i = 4 * (y * w + x);
      if (Math.abs(px[i] - ref[0]) + Math.abs(px[i + 1] - ref[1]) + Math.abs(px[i + 2] - ref[2]) > 24) lit[x < w / 2 ? 0 : 1]++;
    }
    return lit.map((n) => +(n / (w * h / 2)).toFixed(4));
  }
  window.viewerSetTime = (t) => {
    playing = false;
    $('play').textContent = 'play';
    setTime(t);
    draw();
    state.coverage = coverage();
    return window.viewerState();
  };
  window.viewerSetClip = (i) => { choose(i); draw(); return window.viewerState(); };

  let playing = true;
  $('play').onclick = () => { playing = !playing; $('play').textContent = playing ? 'pause' : 'play'; };
  select.onchange = () => choose(Number(select.value));
  $('time').oninput = () => { playing = false; $('play').textContent = 'play'; setTime(Number($('time').value)); };
  $('wire').onchange = () => {
    for (const m of models) m.scene.traverse((o) => {
      if (o.isMesh) for (const mat of [].concat(o.material)) mat.wireframe = $('wire').checked;
    });
  };

  function draw() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.floor(w * renderer.getPixelRatio()) || canvas.height !== Math.floor(h * renderer.getPixelRatio()))
      renderer.setSize(w, h, false);
    camera.aspect = (w / 2) / h;
    camera.updateProjectionMatrix();
    models.forEach((m, i) => {
      renderer.setViewport(i * w / 2, 0, w / 2, h);
      renderer.setScissor(i * w / 2, 0, w / 2, h);
      renderer.setClearColor(0x2a2d30);
      renderer.render(m.scene, camera);
    });
  }
  const clock = new THREE.Clock();
  renderer.setAnimationLoop(() => {
    const dt = clock.getDelta();
    if (playing && duration) setTime(state.time + dt * Number($('speed').value));
    draw();
  });
  choose(clips.length ? 0 : -1);
  draw();
  $('msg').remove();
  state.ready = true;
}

main().catch((e) => {
  state.error = String(e && e.message || e);
  $('msg').textContent = 'error: ' + state.error;
  console.error(e);
});
