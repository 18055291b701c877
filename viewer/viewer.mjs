// The original (left) and its LOD (right), each posed by its own skin and clips, at the same
// clip and time, seen through one camera: differences that only show in motion (elbows,
// knees, shoulders) are side by side. Query: ?a=URL&b=URL (serve.mjs sets them).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { bounds, countMeshes, coverage, framingCamera } from './scene_tools.mjs';

const params = new URLSearchParams(location.search);
const urls = [params.get('a'), params.get('b')];
const $ = (id) => document.getElementById(id);
const state = { ready: false, error: null, files: urls, triangles: [], skinnedMeshes: [], clips: [], clip: null, time: 0 };
window.viewerState = () => JSON.parse(JSON.stringify(state));

function setup(gltf) {
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 2.5);
  sun.position.set(1, 2, 3);
  scene.add(sun);
  return { gltf, scene, mixer: new THREE.AnimationMixer(gltf.scene), action: null };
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
    const counts = countMeshes(m.scene);
    const tris = counts.triangles, skinned = counts.skinned.length;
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
  const extent = bounds(models[0].scene);
  // Far enough that the whole bind-pose box fits a half-width viewport, with room to move.
  const camera = framingCamera(extent, 40, [0, 0.4, 3.2]);
  const controls = new OrbitControls(camera, canvas);
  controls.target.copy(extent.centre);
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
  // The clear colour as the canvas holds it (sRGB bytes): what an undrawn pixel reads as.
  const BACKGROUND_BYTES = [0x2a, 0x2d, 0x30];
  window.viewerSetTime = (t) => {
    playing = false;
    $('play').textContent = 'play';
    setTime(t);
    draw();
    // Share of each half's pixels that are not background: a check that both models drew.
    state.coverage = coverage(renderer.getContext(), BACKGROUND_BYTES, 24, 2);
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
