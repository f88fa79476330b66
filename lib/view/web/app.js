// gf-view's page: the model coloured by |u| (three.js, Lut), a spherical probe dragged into it with
// the mouse, and the server's answer (formats/view.md). One request is in flight at a time; mouse
// moves meanwhile are coalesced into the latest, so the page never queues stale pokes.
import * as THREE from 'three';
import { Lut } from 'three/addons/math/Lut.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const $ = (id) => document.getElementById(id);
const FRAME_HEADER = 72;

const state = {
  models: [], model: 0, ws: null, n: 0, rest: null, normals: null, fixed: null, diag: 1,
  inFlight: null, pending: null, frames: 0, lastCommand: '', lastFrame: null, dragging: false,
  latencies: [], arrivals: [], updates: [], servers: [], errors: 0,
};

// Renderer: preserveDrawingBuffer so that tests and screenshots read what is shown.
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setSize(window.innerWidth, window.innerHeight);
$('view').appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d1f23);
const camera = new THREE.PerspectiveCamera(40, window.innerWidth / window.innerHeight, 1e-3, 1e3);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
scene.add(sun);
scene.add(camera);
camera.add(sun);
sun.position.set(1, 2, 3);

const lut = new Lut('rainbow', 256);
const lutCanvas = $('lut');
lutCanvas.width = 1;
lutCanvas.height = 256;
lut.updateCanvas(lutCanvas);

const geometry = new THREE.BufferGeometry();
const restGeometry = new THREE.BufferGeometry();
const mesh = new THREE.Mesh(geometry, new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide }));
const restMesh = new THREE.Mesh(restGeometry, new THREE.MeshBasicMaterial());  // picking only: never drawn
scene.add(mesh);
const probe = new THREE.Mesh(new THREE.SphereGeometry(1, 32, 16),
  new THREE.MeshLambertMaterial({ color: 0xd0d0d8, transparent: true, opacity: 0.45, depthWrite: false }));
probe.visible = false;
scene.add(probe);
const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 1, 0xffffff);
arrow.visible = false;
scene.add(arrow);

// Mine before OrbitControls' own listener: a press on the model is a poke, elsewhere an orbit.
renderer.domElement.addEventListener('pointerdown', onPointerDown);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', () => render());
window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
  render();
});

function render() { renderer.render(scene, camera); }
function status(text) { $('status').textContent = text; }

// ---- the connection ------------------------------------------------------------------------

let readyResolve;
const ready = new Promise((r) => { readyResolve = r; });

function connect(index) {
  if (state.ws) { state.ws.onclose = null; state.ws.close(); }
  state.model = index;
  state.loadedModel = -1;
  state.inFlight = null;
  state.pending = null;
  const ws = new WebSocket(`ws://${location.host}/ws?model=${index}`);
  ws.binaryType = 'arraybuffer';
  state.ws = ws;
  $('connection').textContent = 'connecting';
  ws.onopen = () => { $('connection').textContent = 'connected'; };
  ws.onclose = (e) => {
    $('connection').textContent = `closed (${e.code})`;
    status(e.reason ? `connection closed: ${e.reason}` : 'connection closed');
  };
  ws.onmessage = (e) => {
    if (typeof e.data === 'string') onReply(e.data);
    else if (new TextDecoder().decode(new Uint8Array(e.data, 0, 4)) === 'GFVM') onModel(e.data);
    else onFrame(e.data, performance.now());
  };
}

function onModel(buf) {
  const dv = new DataView(buf);
  const n = dv.getUint32(8, true), m = dv.getUint32(12, true);
  const lo = [0, 1, 2].map((k) => dv.getFloat64(16 + 8 * k, true));
  const hi = [0, 1, 2].map((k) => dv.getFloat64(40 + 8 * k, true));
  let off = 64;
  state.rest = new Float32Array(buf.slice(off, off + 12 * n)); off += 12 * n;
  state.normals = new Float32Array(buf.slice(off, off + 12 * n)); off += 12 * n;
  const tris = new Uint32Array(buf.slice(off, off + 12 * m)); off += 12 * m;
  state.fixed = new Uint8Array(buf.slice(off, off + n));
  state.n = n;
  state.loadedModel = dv.getUint16(6, true);
  state.diag = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(state.rest), 3).setUsage(THREE.DynamicDrawUsage));
  geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(3 * n), 3).setUsage(THREE.DynamicDrawUsage));
  geometry.setIndex(new THREE.BufferAttribute(tris, 1));
  restGeometry.setAttribute('position', new THREE.BufferAttribute(state.rest, 3));
  restGeometry.setIndex(new THREE.BufferAttribute(tris, 1));
  restGeometry.computeBoundingSphere();
  restGeometry.computeBoundingBox();
  restMesh.updateMatrixWorld();
  colour(new Float32Array(n), 0);
  geometry.computeVertexNormals();
  geometry.computeBoundingSphere();
  const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
  controls.target.copy(centre);
  camera.near = state.diag * 1e-3;
  camera.far = state.diag * 100;
  // Up is away from the support (the fixed vertices), snapped to an axis: the model stands as it is held.
  const down = [0, 0, 0];
  let fixedCount = 0;
  for (let v = 0; v < n; v++)
    if (state.fixed[v]) { fixedCount++; for (let k = 0; k < 3; k++) down[k] += state.rest[3 * v + k]; }
  let upAxis = 2, upSign = 1;
  if (fixedCount > 0) {
    const d = [0, 1, 2].map((k) => down[k] / fixedCount - centre.getComponent(k));
    upAxis = [0, 1, 2].reduce((best, k) => (Math.abs(d[k]) > Math.abs(d[best]) ? k : best), 0);
    upSign = d[upAxis] > 0 ? -1 : 1;
  }
  const up = new THREE.Vector3().setComponent(upAxis, upSign);
  const side = new THREE.Vector3().setComponent((upAxis + 1) % 3, 1);
  const front = new THREE.Vector3().crossVectors(up, side);
  const eye = new THREE.Vector3().addScaledVector(up, 0.45).addScaledVector(side, 0.35).addScaledVector(front, 1.2);
  camera.position.copy(centre).add(eye.normalize().multiplyScalar(state.diag * 1.5));
  camera.up.copy(up);
  camera.updateProjectionMatrix();
  controls.update();
  if (!(Number($('radius').value) > 0)) $('radius').value = fmt(state.diag * 0.1);
  if (!(Number($('value').value) > 0) && $('mode').value === 'depth') $('value').value = fmt(state.diag * 0.02);
  const info = state.models[state.model];
  $('model-name').textContent = info ? `· ${info.name}` : '';
  document.title = info ? `gf-view · ${info.name}` : 'gf-view';
  probe.visible = false;
  arrow.visible = false;
  render();
  status(info ? `${info.name}: ${n} vertices, ${info.kind}` : '');
  readyResolve();
}

function onReply(text) {
  for (const line of text.split('\n')) {
    if (!line) continue;
    if (line.startsWith('error')) { state.errors++; status(line); console.warn(`gf-view: ${line}`); }
    const d = /^ok depth (\S+)/.exec(line);
    if (d && state.inFlight) state.inFlight.depth = Number(d[1]);
  }
  // A request with no solve in it (or a failed one) gets no frame: it is over with its replies.
  if (state.inFlight && !state.inFlight.solves) finish(null);
}

function onFrame(buf, arrived) {
  const dv = new DataView(buf);
  const h = {
    frame: dv.getUint32(8, true), flags: dv.getUint16(6, true), n: dv.getUint32(12, true),
    force: [dv.getFloat64(16, true), dv.getFloat64(24, true), dv.getFloat64(32, true)],
    contact: dv.getUint32(40, true), constraints: dv.getUint32(44, true), level: dv.getInt32(48, true),
    solveUs: dv.getFloat32(52, true), fieldUs: dv.getFloat32(56, true), sendUs: dv.getFloat32(60, true),
    scale: dv.getFloat32(64, true), status: dv.getUint32(68, true),
  };
  const t0 = performance.now();
  if (!(h.flags & 1)) {
    const q = new Int16Array(buf, FRAME_HEADER, 3 * h.n);
    const pos = geometry.attributes.position.array, rest = state.rest;
    const mag = new Float32Array(h.n);
    let max = 0;
    for (let v = 0; v < h.n; v++) {
      const ux = q[3 * v] * h.scale, uy = q[3 * v + 1] * h.scale, uz = q[3 * v + 2] * h.scale;
      pos[3 * v] = rest[3 * v] + ux; pos[3 * v + 1] = rest[3 * v + 1] + uy; pos[3 * v + 2] = rest[3 * v + 2] + uz;
      const a = Math.sqrt(ux * ux + uy * uy + uz * uz);
      mag[v] = a;
      if (a > max) max = a;
    }
    geometry.attributes.position.needsUpdate = true;
    colour(mag, max);
    geometry.computeVertexNormals();
  }
  showReadout(h);
  render();
  const update = performance.now() - t0;
  state.frames++;
  state.lastFrame = h;
  const request = state.inFlight;
  requestAnimationFrame(() => {
    // The frame has been presented: from the mouse event (or the call) to now.
    const presented = performance.now();
    const latency = request ? presented - request.t : NaN;
    state.latencies.push(latency);
    state.arrivals.push(request ? arrived - request.t : NaN);  // event → frame message received
    state.updates.push(update);
    state.servers.push((h.solveUs + h.fieldUs + h.sendUs) / 1000);
    $('update-ms').textContent = `${update.toFixed(2)} ms`;
    $('latency-ms').textContent = Number.isFinite(latency) ? `${latency.toFixed(1)} ms` : '–';
    finish({ header: h, update, latency, arrived, command: request ? request.command : '' });
  });
}

function colour(mag, max) {
  const c = geometry.attributes.color.array;
  // Round-off (|u| ~ 1e-18 with no load) is not coloured as if it were a field.
  const top = Math.max(max, 1e-9 * state.diag);
  lut.setMin(0);
  lut.setMax(top);
  for (let v = 0; v < mag.length; v++) {
    if (state.fixed[v]) { c[3 * v] = c[3 * v + 1] = c[3 * v + 2] = 0.42; continue; }
    const col = lut.getColor(mag[v]);
    c[3 * v] = col.r; c[3 * v + 1] = col.g; c[3 * v + 2] = col.b;
  }
  geometry.attributes.color.needsUpdate = true;
  $('lut-max').textContent = top.toPrecision(3);
  $('lut-mid').textContent = (top / 2).toPrecision(3);
}

function showReadout(h) {
  const [fx, fy, fz] = h.force;
  const f = Math.hypot(fx, fy, fz);
  const el = $('force');
  el.textContent = f > 0 ? f.toPrecision(6) : '0';
  el.dataset.force = `${fx} ${fy} ${fz}`;  // full precision, for tests
  $('direction').textContent = f > 0 ? `(${(fx / f).toFixed(3)}, ${(fy / f).toFixed(3)}, ${(fz / f).toFixed(3)})` : '–';
  $('contact').textContent = String(h.contact);
  $('level').textContent = h.level >= 0 ? String(h.level) : 'finest';
  $('solve-us').textContent = `${h.solveUs.toFixed(0)} µs`;
  $('server-us').textContent = `${h.fieldUs.toFixed(0)} + ${h.sendUs.toFixed(0)} µs`;
  if (f > 0 && probe.visible) {
    // The arrow is the force on the probe (−F: what a haptic device would render), from its centre.
    arrow.position.copy(probe.position);
    arrow.setDirection(new THREE.Vector3(-fx / f, -fy / f, -fz / f));
    arrow.setLength(state.diag * 0.25, state.diag * 0.05, state.diag * 0.025);
    arrow.visible = true;
  } else {
    arrow.visible = false;
  }
  const unconverged = 'contact did not converge in this frame (the active set hit its round limit)';
  if (h.status & 4) status(unconverged);
  else if ($('status').textContent === unconverged) status('');
}

// ---- requests: one in flight, the latest waiting ----------------------------------------------

function request(command, solves, t, extra = {}) {
  const r = { command, solves, t, ...extra };
  if (!state.ws || state.ws.readyState !== WebSocket.OPEN) return Promise.reject(new Error('not connected'));
  const done = new Promise((resolve) => { r.resolve = resolve; });
  if (state.inFlight) {
    if (state.pending) state.pending.resolve(null);  // superseded
    state.pending = r;
  } else {
    send(r);
  }
  return done;
}

function send(r) {
  state.inFlight = r;
  state.lastCommand = r.command;
  document.body.dataset.command = r.command;
  state.ws.send(r.command);
}

function finish(result) {
  const r = state.inFlight;
  state.inFlight = null;
  if (r) {
    if (r.onDone) r.onDone(r);
    r.resolve(result);
  }
  if (state.pending) { const p = state.pending; state.pending = null; send(p); }
}

function fmt(x) { return String(Number(x.toPrecision(9))); }

function probeCommand(point, normal, radius, value, mode) {
  const p = point.map(fmt).join(' '), n = normal.map(fmt).join(' ');
  return mode === 'force' ? `probe press ${p} ${n} ${fmt(radius)} ${fmt(value)}\nsolve`
                          : `probe tool ${p} ${n} ${fmt(radius)} ${fmt(value)}\nsolve`;
}

// Press the probe at a surface point (rest coordinates) with its outward normal.
function poke(point, normal, t = performance.now()) {
  const radius = Number($('radius').value), value = Number($('value').value), mode = $('mode').value;
  const command = probeCommand(point, normal, radius, value, mode);
  const nn = new THREE.Vector3(...normal).normalize();
  const place = (depth) => {
    probe.scale.setScalar(radius);
    probe.position.set(...point).addScaledVector(nn, radius - depth);
    probe.visible = true;
  };
  if (mode === 'depth') place(value);
  return request(command, 1, t, { onDone: (r) => { if (mode === 'force' && Number.isFinite(r.depth)) { place(r.depth); render(); } } });
}

// ---- the mouse -------------------------------------------------------------------------------

const raycaster = new THREE.Raycaster();
function pick(clientX, clientY) {
  const rect = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const hit = raycaster.intersectObject(restMesh, false)[0];
  if (!hit || !hit.face) return null;
  const { a, b, c } = hit.face;
  const N = state.normals;
  let w = hit.barycoord;
  if (!w) w = new THREE.Vector3(1 / 3, 1 / 3, 1 / 3);
  const nrm = [0, 1, 2].map((k) => w.x * N[3 * a + k] + w.y * N[3 * b + k] + w.z * N[3 * c + k]);
  const len = Math.hypot(...nrm);
  if (!(len > 0)) return null;
  // The vertex nearest the hit, if it is fixed, cannot be pressed: say so rather than fail silently.
  return { point: [hit.point.x, hit.point.y, hit.point.z], normal: nrm.map((x) => x / len) };
}

function onPointerDown(e) {
  if (e.button !== 0 || !state.n) return;
  const hit = pick(e.clientX, e.clientY);
  if (!hit) return;
  controls.enabled = false;
  state.dragging = true;
  renderer.domElement.setPointerCapture(e.pointerId);
  poke(hit.point, hit.normal, e.timeStamp || performance.now());
}
renderer.domElement.addEventListener('pointermove', (e) => {
  if (!state.dragging) return;
  const hit = pick(e.clientX, e.clientY);
  if (hit) poke(hit.point, hit.normal, e.timeStamp || performance.now());
});
renderer.domElement.addEventListener('pointerup', (e) => {
  if (!state.dragging) return;
  state.dragging = false;
  controls.enabled = true;
  renderer.domElement.releasePointerCapture(e.pointerId);
});

// ---- controls --------------------------------------------------------------------------------

function reset() {
  probe.visible = false;
  arrow.visible = false;
  return request('clear\nsolve', 1, performance.now());
}
$('reset').addEventListener('click', () => reset());
// Each mode keeps its own value; the first switch to force mode starts from the force shown.
const values = { depth: '', force: '' };
let mode = 'depth';
$('mode').addEventListener('change', () => {
  values[mode] = $('value').value;
  mode = $('mode').value;
  $('value-label').textContent = mode;
  if (mode === 'force' && !values.force && state.lastFrame) {
    const f = Math.hypot(...state.lastFrame.force);
    if (f > 0) values.force = fmt(f);
  }
  $('value').value = values[mode];
});
$('model').addEventListener('change', () => connect(Number($('model').value)));

async function start() {
  const info = await (await fetch('/models.json')).json();
  state.models = info.models;
  for (const m of info.models) {
    const o = document.createElement('option');
    o.value = String(m.index);
    o.textContent = `${m.name} (${m.kind})`;
    $('model').appendChild(o);
  }
  $('model').disabled = info.models.length < 2;
  connect(0);
}

// For tests and benchmarks (tests/view/, bench/view_latency.mjs): the page's own entry points.
const gl = renderer.getContext();
let toolsHidden = null; // surfaceOnly: the probe's and the arrow's visibility while hidden
window.gfView = {
  ready,
  webgl: typeof WebGL2RenderingContext !== 'undefined' && gl instanceof WebGL2RenderingContext ? 2 : gl ? 1 : 0,
  state,
  poke,
  reset,
  pick,
  connect,
  command: (text) => request(text, (text.match(/^solve\s*$/gm) || []).length, performance.now()),
  probeCentre: () => (probe.visible ? probe.position.clone() : null),
  // Draws the surface alone (probe and force arrow hidden), or everything again: the browser test
  // compares the surface's own pixels under the probe before and after a poke, so the translucent
  // probe cannot stand in for the deformation.
  surfaceOnly: (on) => {
    if (on && !toolsHidden) {
      toolsHidden = [probe.visible, arrow.visible];
      probe.visible = arrow.visible = false;
    } else if (!on && toolsHidden) {
      [probe.visible, arrow.visible] = toolsHidden;
      toolsHidden = null;
    }
    render();
  },
  // The canvas pixel where a world point shows (CSS pixels, from the top left).
  screenOf: (p) => {
    const v = new THREE.Vector3(...p).project(camera);
    const rect = renderer.domElement.getBoundingClientRect();
    return [rect.left + ((v.x + 1) / 2) * rect.width, rect.top + ((1 - v.y) / 2) * rect.height];
  },
};
start().catch((e) => { status(`cannot load the model list: ${e}`); console.error(e); });
