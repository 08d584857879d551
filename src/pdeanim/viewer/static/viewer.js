// pdeanim viewer: plays the .glb loops the server was given, side by side and in sync.
//
// Query parameters: t=SECONDS (paused still, mixer.setTime), loop=once (clamp at the
// closing key: t=T shows the key at T instead of wrapping to 0), speed=X, wireframe=1,
// spine=0|1, floor=0 (no floor grid under files in metres), view=iso|side|top|front,
// fit=shared (one scale for all views; default: each view fits its own cycle), inplace=0 (show a forward-walking cycle as stored instead of
// on a treadmill), hud=0 (canvas only), files=0,2 (a subset).
// When everything is loaded and drawn: window.__viewer.ready = true, document.title = 'ready'.
// On failure: window.__viewer.error = '...', document.title = 'error'.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const params = new URLSearchParams(location.search);
const COLORS = [0x5b8fd6, 0xe0894a, 0x59ad76, 0xb36fc4, 0xc9b037, 0x4fb3bf];
const VIEW_DIRS = { iso: [1, 0.6, 0.8], side: [1, 0.05, 0], top: [0.02, 1, 0], front: [0, 0.05, 1] };
const FOV = 35;
const MAX_SAMPLED_VERTICES = 4000;

const state = (window.__viewer = {
  ready: false, error: null, webgl: null, three: THREE.REVISION,
  clips: 0, morphTargets: 0, views: [],
  time: 0, playing: true, speed: 1, wireframe: false, spine: true, floor: true, loop: 'repeat', fit: 'own', inplace: true, renders: 0,
});

function fail(message) {
  state.error = String(message);
  document.title = 'error';
  const box = document.getElementById('message');
  box.hidden = false;
  box.textContent = 'pdeanim view: ' + state.error;
  console.error('pdeanim view:', state.error);
}

function numberParam(name, fallback) {
  if (!params.has(name)) return fallback;
  const value = Number(params.get(name));
  if (!Number.isFinite(value)) throw new Error(`query parameter ${name}=${params.get(name)} is not a number`);
  return value;
}

const views = [];
let renderer, canvas, proxy, controls;
let refPeriod = 0, refFps = 24, samePeriods = true;
let dirty = true; // redraw only when something changed (SwiftShader draws on the CPU)
const redraw = () => { dirty = true; };

// ----------------------------------------------------------------------------- time

function setLoopMode(view, once) {
  view.loopOnce = !!once;
  for (const action of view.actions) {
    action.setLoop(once ? THREE.LoopOnce : THREE.LoopRepeat, Infinity);
    action.clampWhenFinished = true;
  }
}

// Where in its own loop a view is at global time t (seconds, on [0, T]).
function viewPhase(view, t) {
  if (!(view.period > 0)) return 0;
  if (view.loopOnce) return Math.min(Math.max(t, 0), view.period);
  return ((t % view.period) + view.period) % view.period;
}

function applyViewTime(view, t) {
  for (const action of view.actions) { action.paused = false; action.enabled = true; }
  view.mixer.setTime(t);
  const phase = viewPhase(view, t);
  if (view.offset) {
    // Shown in place: a cycle that walks forward by `offset` (metadata forward_offset_m) has
    // its closing key = frame 0, so the file itself glides back by the whole stride during
    // the last frame interval. Subtract the steady forward motion, offset * phase / T, and
    // add back the closing key's weight times offset, so the last interval ends at frame 0
    // + offset instead: seamless on a treadmill.
    const kf = phase * view.fps;
    const closing = kf > view.frames - 1 ? Math.min(1, kf - (view.frames - 1)) : 0;
    view.root.position.copy(view.offset).multiplyScalar(closing - phase / view.period);
  }
  view.root.updateMatrixWorld(true);
  updateSpine(view, phase);
}

function applyTime(t) {
  state.time = t;
  dirty = true;
  for (const view of views) applyViewTime(view, t);
  updateClock();
}

function wrap(t) {
  if (!(refPeriod > 0)) return t;
  return ((t % refPeriod) + refPeriod) % refPeriod;
}

function step(direction) {
  state.playing = false;
  updatePlayButton();
  const k = Math.round(wrap(state.time) * refFps) + direction;
  const frames = Math.max(1, Math.round(refPeriod * refFps));
  applyTime((((k % frames) + frames) % frames) / refFps);
}

// ----------------------------------------------------------------------------- spine

function makeSpine(view, info) {
  const spine = info && info.spine;
  if (!Array.isArray(spine) || !spine.length || !Array.isArray(spine[0]) || !spine[0].length) return;
  const F = spine.length, S = spine[0].length;
  const data = new Float32Array(F * S * 3);
  for (let f = 0; f < F; f++) {
    if (!Array.isArray(spine[f]) || spine[f].length !== S) return; // ragged: ignore
    for (let s = 0; s < S; s++) for (let c = 0; c < 3; c++) data[(f * S + s) * 3 + c] = Number(spine[f][s][c]);
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(S * 3), 3));
  const line = new THREE.Line(geometry, new THREE.LineBasicMaterial({ color: 0xd01c1c, depthTest: false }));
  const dots = new THREE.Points(geometry, new THREE.PointsMaterial({ color: 0xd01c1c, size: 4, sizeAttenuation: false, depthTest: false }));
  line.renderOrder = dots.renderOrder = 10;
  line.frustumCulled = dots.frustumCulled = false;
  const group = new THREE.Group();
  group.add(line, dots);
  view.scene.add(group);
  view.spine = { data, F, S, geometry, group };
}

function updateSpine(view, phase) {
  const sp = view.spine;
  if (!sp) return;
  sp.group.visible = state.spine;
  sp.group.position.copy(view.root.position); // the in-place shift, when there is one
  // same LINEAR key interpolation as the morph weights; key F is frame 0 (the closing key)
  const kf = phase * view.fps;
  const k = Math.min(Math.floor(kf), sp.F);
  const a = kf - k;
  const i0 = k % sp.F, i1 = (k + 1) % sp.F;
  const out = sp.geometry.attributes.position.array;
  for (let j = 0; j < sp.S * 3; j++) out[j] = (1 - a) * sp.data[i0 * sp.S * 3 + j] + a * sp.data[i1 * sp.S * 3 + j];
  sp.geometry.attributes.position.needsUpdate = true;
}

// ----------------------------------------------------------------------------- measuring

function sampler(view) {
  let total = 0;
  for (const m of view.meshes) total += m.geometry.attributes.position.count;
  const stride = Math.max(1, Math.ceil(total / MAX_SAMPLED_VERTICES));
  const picks = [];
  for (const m of view.meshes) {
    const n = m.geometry.attributes.position.count;
    for (let i = 0; i < n; i += stride) picks.push([m, i]);
  }
  const v = new THREE.Vector3();
  return () => {
    const out = new Float64Array(picks.length * 3);
    picks.forEach(([m, i], j) => {
      m.getVertexPosition(i, v);
      v.applyMatrix4(m.matrixWorld);
      out[3 * j] = v.x; out[3 * j + 1] = v.y; out[3 * j + 2] = v.z;
    });
    return out;
  };
}

function maxDistance(a, b) {
  let worst = 0;
  for (let j = 0; j < a.length; j += 3) {
    const d = Math.hypot(a[j] - b[j], a[j + 1] - b[j + 1], a[j + 2] - b[j + 2]);
    if (d > worst) worst = d;
  }
  return worst;
}

// Sample every key time 0, 1/fps, ..., T (the closing key, read with the clip clamped),
// for the camera's bounding box and the seam numbers.
function measure(view) {
  const sample = sampler(view);
  const box = new THREE.Box3();
  applyViewTime(view, 0);
  box.setFromObject(view.root, true);
  const F = view.frames;
  const keys = [];
  setLoopMode(view, true);
  for (let k = 0; k <= F; k++) {
    applyViewTime(view, k === F ? view.period : k / view.fps);
    const p = sample();
    for (let j = 0; j < p.length; j += 3) box.expandByPoint(new THREE.Vector3(p[j], p[j + 1], p[j + 2]));
    keys.push(p);
  }
  setLoopMode(view, state.loop === 'once');
  applyViewTime(view, 0);
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  const result = { size, box };
  if (F >= 1 && view.actions.length) result.seamError = maxDistance(keys[F], keys[0]);
  if (F >= 4 && view.actions.length) {
    // pdeanim.metrics.swim.seam_continuity: the largest second difference of the stored
    // frames at the seam (k = 0 and F-1, wrapping round) over the largest elsewhere.
    const mag = [];
    for (let k = 0; k < F; k++) {
      const a = keys[(k + F - 1) % F], b = keys[k], c = keys[(k + 1) % F];
      let worst = 0;
      for (let j = 0; j < b.length; j += 3) {
        const d = Math.hypot(c[j] - 2 * b[j] + a[j], c[j + 1] - 2 * b[j + 1] + a[j + 1], c[j + 2] - 2 * b[j + 2] + a[j + 2]);
        if (d > worst) worst = d;
      }
      mag.push(worst);
    }
    const inner = Math.max(...mag.slice(1, F - 1));
    const seam = Math.max(mag[0], mag[F - 1]);
    result.seamContinuity = inner > 0 ? seam / inner : (seam > 0 ? Infinity : 0);
  }
  return result;
}

// ----------------------------------------------------------------------------- loading

function keyCount(clip) {
  let n = 0;
  for (const track of clip.tracks) n = Math.max(n, track.times.length);
  return n;
}

async function loadView(entry, index) {
  const loader = new GLTFLoader();
  let gltf;
  const started = performance.now();
  try {
    gltf = await loader.loadAsync(entry.url);
  } catch (err) {
    throw new Error(`${entry.name}: cannot load (${err && err.message ? err.message : err})`);
  }
  const json = gltf.parser.json;
  const sceneDef = (json.scenes || [])[json.scene || 0] || {};
  const info = (sceneDef.extras && typeof sceneDef.extras.pdeanim === 'object') ? sceneDef.extras.pdeanim : null;

  const scene = new THREE.Scene();
  const root = gltf.scene;
  scene.add(root);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8a8a, 1.6));
  const camera = new THREE.PerspectiveCamera(FOV, 1, 0.01, 1000);
  const headlight = new THREE.DirectionalLight(0xffffff, 2.2);
  headlight.position.set(-0.4, 0.8, 1);
  camera.add(headlight);
  scene.add(camera);

  const meshes = [];
  root.traverse((o) => { if (o.isMesh) meshes.push(o); });
  if (!meshes.length) throw new Error(`${entry.name}: the file holds no mesh`);
  const ownMaterials = Array.isArray(json.materials) && json.materials.length > 0;
  let vertices = 0, triangles = 0, morphTargets = 0, joints = 0;
  for (const mesh of meshes) {
    const g = mesh.geometry;
    vertices += g.attributes.position.count;
    triangles += (g.index ? g.index.count : g.attributes.position.count) / 3;
    morphTargets += (g.morphAttributes.position || []).length;
    if (mesh.isSkinnedMesh) joints = Math.max(joints, mesh.skeleton.bones.length);
    if (!ownMaterials) {
      mesh.material = new THREE.MeshStandardMaterial({
        color: COLORS[index % COLORS.length], roughness: 0.6, metalness: 0.0,
        side: THREE.DoubleSide, flatShading: !g.attributes.normal,
      });
    }
    mesh.frustumCulled = false; // morphs and skins move outside the rest-pose bounds
  }

  const mixer = new THREE.AnimationMixer(root);
  const actions = gltf.animations.map((clip) => mixer.clipAction(clip));
  for (const action of actions) action.play();
  const clipDuration = Math.max(0, ...gltf.animations.map((c) => c.duration));
  const period = info && info.period > 0 ? Number(info.period) : clipDuration;
  const keys = gltf.animations.length ? Math.max(...gltf.animations.map(keyCount)) : 1;
  const frames = info && info.frames > 0 ? Number(info.frames) : Math.max(1, keys - 1);
  const fps = info && info.fps > 0 ? Number(info.fps) : (period > 0 ? frames / period : 24);

  const view = {
    index, name: entry.name, url: entry.url, scene, root, camera, meshes, mixer, actions, info,
    period, fps, frames, vertices, triangles, morphTargets, joints, spine: null,
    clips: gltf.animations.map((c) => c.name), offset: null, forward: null,
  };
  const meta = info && info.metadata && typeof info.metadata === 'object' ? info.metadata : {};
  const fwd = meta.forward_offset_m;
  if (Array.isArray(fwd) && fwd.length === 3 && fwd.every(Number.isFinite) && fwd.some((x) => x !== 0)) {
    view.forward = new THREE.Vector3(...fwd);
    if (state.inplace && actions.length && frames >= 2) view.offset = view.forward.clone();
  }
  setLoopMode(view, state.loop === 'once');
  makeSpine(view, info);
  const loaded = performance.now();
  const m = measure(view);
  view.timing = { loadMs: loaded - started, measureMs: performance.now() - loaded };
  view.box = m.box;
  view.center = m.box.getCenter(new THREE.Vector3());
  view.radius = 0.5 * m.size;
  view.metrics = m;
  // a floor grid (0.25 m squares) under people, who stand on y = 0 in metres
  const units = info && info.units;
  if (units === 'm' && Math.abs(m.box.min.y) < 0.1) {
    const extent = Math.max(1, Math.ceil(2 * 1.5 * Math.max(m.box.max.x - m.box.min.x, m.box.max.z - m.box.min.z)) / 2);
    const floor = new THREE.GridHelper(extent, Math.round(extent / 0.25), 0xb0b0b0, 0xd8d8d8);
    floor.position.set(view.center.x, 0, view.center.z);
    scene.add(floor);
    view.floor = floor;
  }
  return view;
}

// ----------------------------------------------------------------------------- layout + drawing

function layout() {
  const W = canvas.clientWidth, H = canvas.clientHeight;
  const n = views.length;
  const cols = n <= 3 ? n : Math.ceil(Math.sqrt(n));
  const rows = Math.ceil(n / cols);
  const w = Math.floor(W / cols), h = Math.floor(H / rows);
  return views.map((_, i) => ({ x: (i % cols) * w, y: Math.floor(i / cols) * h, w, h }));
}

// Camera distance that fits the whole cycle's bounding box for the current orbit direction.
function fitDistance(view, aspect) {
  const q = proxy.quaternion;
  const right = new THREE.Vector3(1, 0, 0).applyQuaternion(q);
  const up = new THREE.Vector3(0, 1, 0).applyQuaternion(q);
  const back = new THREE.Vector3(0, 0, 1).applyQuaternion(q);
  const tanV = Math.tan(THREE.MathUtils.degToRad(FOV / 2));
  const tanH = tanV * aspect;
  const b = view.box;
  let d = 0;
  for (let c = 0; c < 8; c++) {
    const p = new THREE.Vector3(c & 1 ? b.max.x : b.min.x, c & 2 ? b.max.y : b.min.y, c & 4 ? b.max.z : b.min.z).sub(view.center);
    const z = p.dot(back);
    d = Math.max(d, z + Math.abs(p.dot(right)) / tanH, z + Math.abs(p.dot(up)) / tanV);
  }
  return Math.max(d * 1.08, 1e-3);
}

function placeCamera(view, aspect, distance) {
  const cam = view.camera;
  const d = distance * proxy.position.length(); // the orbit controls' zoom
  const back = new THREE.Vector3(0, 0, 1).applyQuaternion(proxy.quaternion);
  cam.position.copy(back).multiplyScalar(d).add(view.center);
  cam.quaternion.copy(proxy.quaternion);
  cam.aspect = aspect;
  const reach = 2 * Math.max(view.radius, distance);
  cam.near = Math.max(1e-4 * d, d - reach);
  cam.far = d + reach;
  cam.updateProjectionMatrix();
}

function render() {
  const W = canvas.clientWidth, H = canvas.clientHeight;
  const size = renderer.getSize(new THREE.Vector2());
  if (size.x !== W || size.y !== H) renderer.setSize(W, H, false);
  renderer.setScissorTest(false);
  renderer.clear();
  renderer.setScissorTest(true);
  const rects = layout();
  // the metrics sit above the pictures, not on them (unless that would squash them);
  // one common height so that side-by-side pictures line up
  const hud = !document.body.classList.contains('nohud');
  const labelStrip = (compact) => {
    let top = 0;
    views.forEach((view, i) => {
      const r = rects[i], label = view.label;
      if (!label || !hud) return;
      label.classList.toggle('compact', compact);
      label.style.left = (r.x + 8) + 'px';
      label.style.top = (r.y + 6) + 'px';
      label.style.maxWidth = Math.max(80, r.w - 16) + 'px';
      top = Math.max(top, label.offsetHeight + 10);
    });
    return top;
  };
  let top = labelStrip(false);
  if (rects.length && top > 0.35 * rects[0].h) top = labelStrip(true);
  if (rects.length && top > 0.35 * rects[0].h) top = 0;
  const aspects = rects.map((r) => r.w / Math.max(1, r.h - top));
  const fits = views.map((view, i) => fitDistance(view, aspects[i]));
  const shared = Math.max(...fits); // fit=shared: one scale for all, so sizes compare
  views.forEach((view, i) => {
    const r = rects[i];
    const y = H - r.y - r.h; // WebGL's origin is bottom left
    renderer.setViewport(r.x, y, r.w, r.h - top);
    renderer.setScissor(r.x, y, r.w, r.h - top);
    placeCamera(view, aspects[i], state.fit === 'shared' ? shared : fits[i]);
    renderer.render(view.scene, view.camera);
  });
  state.renders += 1;
}

// ----------------------------------------------------------------------------- HUD

const $ = (id) => document.getElementById(id);

function fmt(x, digits = 3) {
  if (x === undefined || x === null) return '–';
  if (!Number.isFinite(x)) return String(x);
  if (x !== 0 && (Math.abs(x) < 1e-3 || Math.abs(x) >= 1e5)) return x.toExponential(2);
  return x.toFixed(digits).replace(/\.?0+$/, '') || '0';
}

function escapeHtml(text) {
  return String(text).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
}

// The metrics above each picture. Rows marked `core` stay when space is short (class compact).
function makeLabel(view) {
  const m = view.metrics;
  const units = view.info && view.info.units ? String(view.info.units) : 'model';
  const rows = [
    { text: `${view.frames} frames @ ${fmt(view.fps)} fps, period ${fmt(view.period)} s`, core: true },
    { text: `${view.vertices} vertices, ${view.triangles} triangles` },
    { text: view.joints ? `${view.joints} joints, units: ${units}` : `${view.morphTargets} morph targets, units: ${units}` },
  ];
  if (m.seamError !== undefined) {
    const rel = m.seamError / m.size;
    rows.push({ text: `seam error ${fmt(m.seamError)} (${fmt(100 * rel, 4)} % of size)`, bad: rel > 1e-3, core: rel > 1e-3 });
    if (m.seamContinuity !== undefined) {
      const bad = m.seamContinuity > 3;
      rows.push({ text: `seam continuity ${fmt(m.seamContinuity, 2)} (about 1 or less when seamless)`, bad, core: true });
    }
  } else {
    rows.push({ text: 'no animation (static mesh)', core: true });
  }
  if (!view.spine) rows.push({ text: 'no spine in the file' });
  if (view.forward) {
    const d = `${fmt(view.forward.length())} ${units === 'model' ? 'units' : units}`;
    rows.push({ text: view.offset ? `walks ${d} per cycle: shown in place (inplace=0: as stored)`
      : `walks ${d} per cycle; the closing key is frame 0, so it glides back at the seam`, core: !view.offset });
  }
  const meta = view.info && view.info.metadata ? view.info.metadata : null;
  const metaText = meta ? JSON.stringify(meta, null, 1) : '';
  const div = document.createElement('div');
  div.className = 'label';
  div.innerHTML = `<h2>${escapeHtml(view.name)}</h2>` +
    rows.map((r) => `<div class="${r.bad ? 'bad' : ''} ${r.core ? '' : 'extra'}">${escapeHtml(r.text)}</div>`).join('') +
    (metaText ? `<details class="extra"><summary>metadata</summary><pre>${escapeHtml(metaText)}</pre></details>` : '');
  div.title = rows.map((r) => r.text).join('\n');
  const details = div.querySelector('details');
  if (details) details.addEventListener('toggle', redraw); // the label's height changes the layout
  $('labels').appendChild(div);
  view.label = div;
}

function updateClock() {
  const phase = wrap(state.time);
  const frame = refPeriod > 0 ? Math.floor(phase * refFps + 1e-6) : 0;
  $('clock').textContent = `t = ${phase.toFixed(3)} s  frame ${frame}`;
  if (refPeriod > 0 && document.activeElement !== $('scrub')) $('scrub').value = String(Math.round(1000 * phase / refPeriod));
}

function updatePlayButton() {
  $('play').innerHTML = state.playing ? '&#10074;&#10074;' : '&#9654;';
}

function setWireframe(on) {
  state.wireframe = !!on;
  dirty = true;
  $('wire').checked = state.wireframe;
  for (const view of views) for (const mesh of view.meshes) {
    for (const mat of Array.isArray(mesh.material) ? mesh.material : [mesh.material]) mat.wireframe = state.wireframe;
  }
}

function setSpine(on) {
  state.spine = !!on;
  dirty = true;
  $('spine').checked = state.spine;
  for (const view of views) updateSpine(view, viewPhase(view, state.time));
}

function setFloor(on) {
  state.floor = !!on;
  $('floor').checked = state.floor;
  for (const view of views) if (view.floor) view.floor.visible = state.floor;
  dirty = true;
}

function setSpeed(x) {
  if (!(x > 0)) return;
  state.speed = x;
  const sel = $('speed');
  if (![...sel.options].some((o) => Number(o.value) === x)) sel.add(new Option(`${x}×`, String(x)));
  sel.value = String(x);
}

function setView(name) {
  const dir = VIEW_DIRS[name] || VIEW_DIRS.iso;
  proxy.position.set(...dir).normalize();
  proxy.lookAt(0, 0, 0);
  controls.update();
  $('view').value = VIEW_DIRS[name] ? name : 'iso';
}

function play(on) {
  state.playing = on === undefined ? !state.playing : !!on;
  updatePlayButton();
}

function wireHud() {
  $('play').onclick = () => play();
  $('back').onclick = () => step(-1);
  $('fwd').onclick = () => step(+1);
  $('scrub').oninput = () => { play(false); applyTime(refPeriod * Number($('scrub').value) / 1000); };
  $('speed').onchange = () => setSpeed(Number($('speed').value));
  $('wire').onchange = () => setWireframe($('wire').checked);
  $('spine').onchange = () => setSpine($('spine').checked);
  $('floor').onchange = () => setFloor($('floor').checked);
  $('view').onchange = () => setView($('view').value);
  window.addEventListener('keydown', (ev) => {
    if (ev.target && ev.target.tagName === 'SELECT') return;
    const speeds = [0.1, 0.25, 0.5, 1, 2, 4];
    const i = speeds.indexOf(state.speed);
    switch (ev.key) {
      case ' ': play(); break;
      case 'ArrowLeft': step(-1); break;
      case 'ArrowRight': step(+1); break;
      case 'w': case 'W': setWireframe(!state.wireframe); break;
      case 's': case 'S': setSpine(!state.spine); break;
      case 'f': case 'F': setFloor(!state.floor); break;
      case '[': setSpeed(speeds[Math.max(0, (i < 0 ? 3 : i) - 1)]); break;
      case ']': setSpeed(speeds[Math.min(speeds.length - 1, (i < 0 ? 3 : i) + 1)]); break;
      case '1': setView('iso'); break;
      case '2': setView('side'); break;
      case '3': setView('top'); break;
      case '4': setView('front'); break;
      default: return;
    }
    ev.preventDefault();
  });
}

// ----------------------------------------------------------------------------- main

async function main() {
  const pageStart = performance.now();
  if (params.get('hud') === '0') document.body.classList.add('nohud');
  state.loop = params.get('loop') === 'once' ? 'once' : 'repeat';
  state.fit = params.get('fit') === 'shared' ? 'shared' : 'own';
  state.inplace = params.get('inplace') !== '0';
  const still = params.has('t');
  const t0 = numberParam('t', 0);
  const speed = numberParam('speed', 1);

  canvas = $('canvas');
  try {
    renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  } catch (err) {
    throw new Error('WebGL is not available in this browser: ' + (err && err.message ? err.message : err));
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(0xffffff, 1);
  const gl = renderer.getContext();
  const isWebgl2 = typeof WebGL2RenderingContext !== 'undefined' && gl instanceof WebGL2RenderingContext;
  const debugInfo = gl.getExtension('WEBGL_debug_renderer_info');
  state.webgl = (isWebgl2 ? 'webgl2 ' : 'webgl ') + gl.getParameter(debugInfo ? debugInfo.UNMASKED_RENDERER_WEBGL : gl.RENDERER);

  const response = await fetch('/files.json');
  if (!response.ok) throw new Error(`/files.json: HTTP ${response.status}`);
  let entries = (await response.json()).files;
  if (params.has('files')) {
    const picked = params.get('files').split(',').filter((s) => s !== '').map(Number);
    if (picked.some((i) => !Number.isInteger(i) || i < 0 || i >= entries.length)) {
      throw new Error(`files=${params.get('files')}: indices must be 0..${entries.length - 1}`);
    }
    entries = picked.map((i) => entries[i]);
  }
  if (!entries.length) throw new Error('no files to show');

  const loaded = await Promise.all(entries.map((e, i) => loadView(e, i)));
  views.push(...loaded);
  refPeriod = views[0].period;
  refFps = views[0].fps;
  samePeriods = views.every((v) => Math.abs(v.period - refPeriod) <= 1e-6 * Math.max(1, refPeriod));

  proxy = new THREE.PerspectiveCamera(FOV, 1, 0.01, 100);
  controls = new OrbitControls(proxy, canvas);
  controls.enablePan = false;
  controls.minDistance = 0.2;
  controls.maxDistance = 8;
  setView(params.get('view') || 'iso');
  controls.addEventListener('change', redraw);
  window.addEventListener('resize', redraw);

  for (const view of views) makeLabel(view);
  wireHud();
  setSpeed(speed);
  setWireframe(params.get('wireframe') === '1');
  setSpine(params.get('spine') !== '0');
  setFloor(params.get('floor') !== '0');
  $('floor').parentElement.hidden = !views.some((v) => v.floor);
  state.playing = !still;
  updatePlayButton();
  applyTime(t0);

  state.views = views.map((v) => ({
    name: v.name, url: v.url, frames: v.frames, fps: v.fps, period: v.period,
    vertices: v.vertices, triangles: v.triangles, morphTargets: v.morphTargets, joints: v.joints,
    clips: v.clips, hasSpine: !!v.spine, hasFloor: !!v.floor, spinePoints: v.spine ? v.spine.S : 0,
    units: v.info && v.info.units ? v.info.units : null,
    forward: v.forward ? v.forward.toArray() : null, inPlace: !!v.offset,
    seamError: v.metrics.seamError ?? null, seamContinuity: v.metrics.seamContinuity ?? null,
    size: v.metrics.size, center: v.center.toArray(), radius: v.radius, timing: v.timing,
  }));
  state.clips = views.reduce((n, v) => n + v.clips.length, 0);
  state.morphTargets = views.reduce((n, v) => n + v.morphTargets, 0);
  state.samePeriods = samePeriods;
  state.control = {
    play: () => play(true), pause: () => play(false), toggle: () => play(), step,
    setTime: (t) => { play(false); applyTime(Number(t)); render(); },
    setSpeed, setWireframe, setSpine, setFloor, setView, render: () => { render(); dirty = false; },
  };

  render();
  dirty = false;
  let last = performance.now();
  const tick = (now) => {
    const dt = Math.min(0.25, (now - last) / 1000);
    last = now;
    if (state.playing) {
      let t = state.time + dt * state.speed;
      if (samePeriods) t = wrap(t);
      applyTime(t);
    }
    if (dirty) { dirty = false; render(); }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
  state.readyMs = performance.now() - pageStart;
  state.ready = true;
  document.title = 'ready';
}

main().catch((err) => fail(err && err.message ? err.message : err));
