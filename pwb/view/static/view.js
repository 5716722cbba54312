// The Perceptive Workbench live view: the desk mirrored in three.js from pwb's WebSocket.
//
// Messages (pwb/view/protocol.py): "hello" (desk, views, object classes) then "frame"
// snapshots (objects, cursors, blobs, 3D pointers, mode, meshes). World frame of pwb: desk
// metres, x to the user's right, y away from the user, z up. A frame is applied in the next
// animation frame (only the newest one if several came meanwhile) and the scene is drawn
// only when something changed. Read-only: the page never sends anything.
//
// window.__pwbState (read-only, a frozen copy made on each read) tells what the scene
// holds, read back from the scene graph: for tests and for anyone scripting the page.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { CSS2DRenderer, CSS2DObject } from 'three/addons/renderers/CSS2DRenderer.js';

const PROTOCOL = 1;
const KEEP = 600;                  // latency samples kept for the state hook
const RAY_FREE_M = 1.5;            // length of a ray that never meets the desk
const PALETTE = [0x56a0e0, 0x60c080, 0xd08850, 0xb070d0, 0xd0c050, 0x50c0c0];
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);

const $ = (id) => document.getElementById(id);
const token = new URLSearchParams(location.search).get('token');
const withToken = (path) => (token ? `${path}?token=${encodeURIComponent(token)}` : path);

// -- scene ----------------------------------------------------------------------------------
const container = $('scene');
const renderer = new THREE.WebGLRenderer({ antialias: true });
renderer.setPixelRatio(window.devicePixelRatio);
container.appendChild(renderer.domElement);
const labels = new CSS2DRenderer();
Object.assign(labels.domElement.style, { position: 'absolute', top: '0', pointerEvents: 'none' });
container.appendChild(labels.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1b1f24);
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 50);
camera.position.set(0, -1.1, 0.8);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener('change', requestRender);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(0.6, -1.0, 2.0);
scene.add(sun);

const deskGroup = new THREE.Group();
scene.add(deskGroup);
const objects = new Map();   // id -> {group, fill, outline, label, cls}
const meshes = new Map();    // id -> {status, wrapper, pose, url}
const cursors = new Map();   // id -> Object3D
const blobs = new Map();     // id -> LineLoop (userData: x y a w h)
const pointers = new Map();  // id -> {group, tip, ray, data}
const loader = new GLTFLoader();

const S = {
  conn: 'connecting', connected: false, hello: null, pending: null, frame: null,
  attempts: 0, recv: [], wsToPage: [], frameToPage: [], coalesced: 0, messages: 0,
  errors: [], view: null, deskZ: 0,
};
window.addEventListener('error', (e) => S.errors.push(String(e.message || e)));
window.addEventListener('unhandledrejection', (e) => S.errors.push(String(e.reason)));

function push(arr, v) { arr.push(v); if (arr.length > KEEP) arr.shift(); }
function median(a) {
  if (!a.length) return NaN;
  const s = [...a].sort((x, y) => x - y);
  return s[Math.floor(s.length / 2)];
}
function disposeTree(obj) {
  obj.traverse((o) => {
    if (o.geometry) o.geometry.dispose();
    if (o.material) [].concat(o.material).forEach((m) => m.dispose());
    if (o.isCSS2DObject) o.element.remove();
  });
  obj.removeFromParent();
}

// -- the desk -------------------------------------------------------------------------------
function buildDesk(desk) {
  [...deskGroup.children].forEach(disposeTree);
  const { width: w, depth: d, z } = desk;
  S.deskZ = z;
  const glass = new THREE.Mesh(new THREE.BoxGeometry(w, d, 0.02),
    new THREE.MeshStandardMaterial({ color: 0xc4d4dc, roughness: 0.9, metalness: 0.0,
                                     transparent: true, opacity: 0.6 }));
  glass.position.set(0, 0, z - 0.0101);
  deskGroup.add(glass);
  const pts = [];
  for (let x = -w / 2; x <= w / 2 + 1e-9; x += 0.1) pts.push(x, -d / 2, z, x, d / 2, z);
  for (let y = -d / 2; y <= d / 2 + 1e-9; y += 0.1) pts.push(-w / 2, y, z, w / 2, y, z);
  const grid = new THREE.BufferGeometry();
  grid.setAttribute('position', new THREE.Float32BufferAttribute(pts, 3));
  deskGroup.add(new THREE.LineSegments(grid, new THREE.LineBasicMaterial(
    { color: 0x56656d, transparent: true, opacity: 0.6 })));
  const rim = new THREE.BufferGeometry().setFromPoints([[-w, -d], [w, -d], [w, d], [-w, d]]
    .map(([x, y]) => new THREE.Vector3(x / 2, y / 2, z + 0.0005)));
  deskGroup.add(new THREE.LineLoop(rim, new THREE.LineBasicMaterial({ color: 0xe0e8f0 })));
  const user = label('user stands here', 'label');
  user.position.set(0, -d / 2 - 0.06, z);
  deskGroup.add(user);
  const size = label(`${(w * 100).toFixed(0)} cm x ${(d * 100).toFixed(0)} cm`, 'label');
  size.position.set(w / 2 - 0.12, d / 2 + 0.05, z);
  deskGroup.add(size);
}

function label(text, cls) {
  const div = document.createElement('div');
  div.className = cls;
  div.textContent = text;
  return new CSS2DObject(div);
}

// -- objects --------------------------------------------------------------------------------
function footprintOf(classId) {
  const c = S.hello && S.hello.classes[String(classId)];
  if (c && c.footprint.length >= 3) return c.footprint;
  return [[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]];  // unknown class
}

function makeObject(o) {
  const group = new THREE.Group();
  const fp = footprintOf(o.class);
  const shape = new THREE.Shape(fp.map(([x, y]) => new THREE.Vector2(x, y)));
  const colour = PALETTE[((o.class % PALETTE.length) + PALETTE.length) % PALETTE.length];
  const fill = new THREE.Mesh(new THREE.ExtrudeGeometry(shape, { depth: 0.01, bevelEnabled: false }),
    new THREE.MeshStandardMaterial({ color: colour, transparent: true, opacity: 0.85 }));
  group.add(fill);
  const outline = new THREE.LineLoop(new THREE.BufferGeometry().setFromPoints(
    fp.map(([x, y]) => new THREE.Vector3(x, y, 0.0105))),
    new THREE.LineBasicMaterial({ color: 0xffffff }));
  group.add(outline);
  const tag = label('', 'label');
  tag.position.set(0, 0, 0.09);
  group.add(tag);
  scene.add(group);
  return { group, fill, outline, label: tag, cls: o.class };
}

function updateObject(rec, o) {
  if (rec.cls !== o.class) return false;  // class changed: rebuild
  rec.group.position.set(o.x, o.y, S.deskZ);
  rec.group.rotation.set(0, 0, o.a);
  rec.label.element.textContent = `${o.name} #${o.id}`;
  rec.data = o;
  return true;
}

// -- meshes: world coordinates as reconstructed, moved with their object since ---------------
function poseMatrix(x, y, a) {
  return new THREE.Matrix4().makeRotationZ(a).setPosition(x, y, 0);
}

function loadMesh(id, m) {
  const rec = { status: 'loading', wrapper: null, pose: m.pose, url: m.url };
  meshes.set(id, rec);
  loader.load(withToken(m.url), (gltf) => {
    const wrapper = new THREE.Group();
    wrapper.matrixAutoUpdate = false;
    gltf.scene.traverse((n) => {
      if (n.isMesh) {
        n.material = new THREE.MeshStandardMaterial({ color: 0x7fc8ff, roughness: 0.6,
                                                      metalness: 0.05, flatShading: true });
      }
    });
    wrapper.add(gltf.scene);
    scene.add(wrapper);
    rec.wrapper = wrapper;
    rec.status = 'loaded';
    placeMeshes();
    requestRender();
  }, undefined, (err) => {
    rec.status = 'failed';
    S.errors.push(`mesh ${id}: ${err && err.message ? err.message : err}`);
  });
}

function placeMeshes() {
  for (const [id, rec] of meshes) {
    const obj = objects.get(id);
    if (obj) obj.fill.visible = rec.status !== 'loaded';
    if (!rec.wrapper) continue;
    rec.wrapper.visible = Boolean(obj);
    if (!obj) continue;
    const [px, py, pa] = rec.pose;
    const o = obj.data;
    rec.wrapper.matrix.copy(poseMatrix(o.x, o.y, o.a).multiply(poseMatrix(px, py, pa).invert()));
    rec.wrapper.matrixWorldNeedsUpdate = true;
  }
}

// -- cursors, blobs, pointers ---------------------------------------------------------------
function makeCursor() {
  const g = new THREE.Group();
  g.add(new THREE.Mesh(new THREE.RingGeometry(0.016, 0.026, 32),
    new THREE.MeshBasicMaterial({ color: 0xffb000, side: THREE.DoubleSide })));
  g.add(new THREE.Mesh(new THREE.CircleGeometry(0.005, 16),
    new THREE.MeshBasicMaterial({ color: 0xffb000 })));
  scene.add(g);
  return g;
}

function makeBlob() {
  const line = new THREE.LineLoop(new THREE.BufferGeometry(),
    new THREE.LineBasicMaterial({ color: 0xe8e870 }));
  scene.add(line);
  return line;
}

function updateBlob(line, b) {
  const c = Math.cos(b.a), s = Math.sin(b.a), hw = b.w / 2, hh = b.h / 2;
  const corners = [[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]].map(([u, v]) =>
    new THREE.Vector3(b.x + c * u - s * v, b.y + s * u + c * v, S.deskZ + 0.003));
  line.geometry.setFromPoints(corners);
  line.userData = b;
}

const UP_Y = new THREE.Vector3(0, 1, 0);
function makePointer() {
  const group = new THREE.Group();
  const red = new THREE.MeshBasicMaterial({ color: 0xff2020 });
  const tip = new THREE.Mesh(new THREE.SphereGeometry(0.015, 16, 12), red);
  const ray = new THREE.Mesh(new THREE.CylinderGeometry(0.006, 0.006, 1, 12), red);
  group.add(tip, ray);
  scene.add(group);
  return { group, tip, ray, hit: null };
}

function updatePointer(rec, p) {
  const tip = new THREE.Vector3(...p.tip);
  const dir = new THREE.Vector3(...p.dir).normalize();
  let len = RAY_FREE_M;
  rec.hit = null;
  if (dir.z < -1e-6) {
    const s = (S.deskZ - tip.z) / dir.z;
    if (s > 0) { len = s; rec.hit = tip.clone().addScaledVector(dir, s); }
  }
  rec.tip.position.copy(tip);
  rec.ray.scale.set(1, len, 1);
  rec.ray.quaternion.setFromUnitVectors(UP_Y, dir);
  rec.ray.position.copy(tip).addScaledVector(dir, len / 2);
  rec.len = len;
}

// keep a map of scene items in step with a list of wire items
function sync(map, items, make, update) {
  const seen = new Set();
  for (const it of items) {
    seen.add(it.id);
    let rec = map.get(it.id);
    if (rec !== undefined && update(rec, it) === false) {
      disposeTree(rec.group || rec);
      rec = undefined;
    }
    if (rec === undefined) {
      rec = make(it);
      map.set(it.id, rec);
      update(rec, it);
    }
  }
  for (const [id, rec] of map) {
    if (!seen.has(id)) { disposeTree(rec.group || rec); map.delete(id); }
  }
}

// -- applying messages ----------------------------------------------------------------------
function applyHello(h) {
  if (h.version !== PROTOCOL) {
    S.errors.push(`protocol ${h.version} from the server, this page speaks ${PROTOCOL}`);
    return;
  }
  const first = S.hello === null;
  S.hello = h;
  buildDesk(h.desk);
  for (const rec of objects.values()) disposeTree(rec.group);
  objects.clear();  // classes may have changed: rebuild on the next frame
  for (const rec of meshes.values()) if (rec.wrapper) disposeTree(rec.wrapper);
  meshes.clear();   // a restarted run numbers its objects afresh: its frames list its meshes
  $('source').textContent = h.source ? `source ${h.source}` : '';
  if (first) setView('user');
}

function applyFrame(f) {
  S.frame = f;
  sync(objects, f.objects, makeObject, updateObject);
  sync(cursors, f.cursors, makeCursor, (g, c) => { g.position.set(c.x, c.y, S.deskZ + 0.002); g.userData = c; });
  sync(blobs, f.blobs, makeBlob, updateBlob);
  sync(pointers, f.pointers, makePointer, updatePointer);
  for (const [k, m] of Object.entries(f.meshes || {})) {
    const id = Number(k);
    if (!meshes.has(id)) loadMesh(id, m);
  }
  placeMeshes();
  const mode = $('mode');
  mode.textContent = `mode: ${f.mode}${f.mode_inferred ? ' (inferred from TUIO)' : ''}`;
  mode.className = `mode-${f.mode}`;
}

let renderQueued = false;
function requestRender() {
  if (!renderQueued) { renderQueued = true; requestAnimationFrame(renderNow); }
}
function renderNow() {
  renderQueued = false;
  const f = S.pending;
  S.pending = null;
  if (f) applyFrame(f);
  renderer.render(scene, camera);
  labels.render(scene, camera);
  if (f) {
    push(S.wsToPage, performance.now() - f._recv);
    push(S.frameToPage, Date.now() - f.wall_ms);
  }
}

// -- views ----------------------------------------------------------------------------------
function setView(name) {
  const v = S.hello && S.hello.views[name];
  if (!v) return;
  camera.position.set(...v.eye);
  controls.target.set(...v.target);
  controls.update();
  S.view = name;
  document.querySelectorAll('#views button').forEach((b) =>
    b.classList.toggle('active', b.dataset.view === name));
  requestRender();
}
document.querySelectorAll('#views button').forEach((b) =>
  b.addEventListener('click', () => setView(b.dataset.view)));

function resize() {
  const w = container.clientWidth, h = container.clientHeight;
  renderer.setSize(w, h);
  labels.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  requestRender();
}
window.addEventListener('resize', resize);
resize();

// -- the connection, with reconnects after the server restarts --------------------------------
function setConn(state, text) {
  S.conn = state;
  const c = $('conn');
  c.className = `conn-${state}`;
  c.textContent = text || state;
}

function connect() {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const ws = new WebSocket(`${proto}//${location.host}${withToken('/ws')}`);
  ws.onopen = () => { S.connected = true; S.attempts = 0; setConn('connected'); };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    S.messages += 1;
    if (msg.type === 'hello') { applyHello(msg); requestRender(); return; }
    if (msg.type !== 'frame') return;
    msg._recv = performance.now();
    push(S.recv, msg._recv);
    if (S.pending) S.coalesced += 1;
    S.pending = msg;
    requestRender();
  };
  ws.onclose = () => {
    S.connected = false;
    const wait = Math.min(5000, 500 * 2 ** S.attempts);
    S.attempts += 1;
    fetch(withToken('/health'), { cache: 'no-store' }).then((r) => {
      if (r.status === 403) setConn('refused', 'token refused: open the URL pwb printed');
      else setConn('reconnecting', `reconnecting in ${(wait / 1000).toFixed(1)} s`);
    }, () => setConn('reconnecting', `server gone, retrying in ${(wait / 1000).toFixed(1)} s`));
    setTimeout(connect, wait);
  };
}
connect();

setInterval(() => {
  const now = performance.now();
  const recent = S.recv.filter((t) => now - t < 2000);
  const fps = recent.length > 1 ? (recent.length - 1) / ((recent.at(-1) - recent[0]) / 1000) : 0;
  S.fps = fps;
  $('rate').textContent = `${fps.toFixed(1)} frames/s`;
  const lat = median(S.frameToPage.slice(-30));
  $('latency').textContent = `frame\u2192page ${Number.isFinite(lat) ? lat.toFixed(1) : '--'} ms`;
}, 250);

// -- the read-only state hook ---------------------------------------------------------------
function readScene() {
  const f = S.frame;
  return {
    protocol: PROTOCOL, connection: S.conn, connected: S.connected,
    seq: f ? f.seq : 0, t: f ? f.t : null, mode: f ? f.mode : null,
    modeInferred: f ? f.mode_inferred : null, modeText: $('mode').textContent,
    status: $('status').textContent.replace(/\s+/g, ' ').trim(),
    desk: S.hello ? S.hello.desk : null, view: S.view,
    camera: camera.position.toArray(),
    objects: [...objects.entries()].map(([id, o]) => ({
      id, class: o.cls, name: o.data.name, label: o.label.element.textContent,
      x: o.group.position.x, y: o.group.position.y, a: o.group.rotation.z,
      footprint: o.fill.visible, mesh: meshes.has(id) ? meshes.get(id).status : null,
    })),
    cursors: [...cursors.entries()].map(([id, g]) => ({ id, x: g.position.x, y: g.position.y })),
    blobs: [...blobs.entries()].map(([id, l]) => ({ id, ...l.userData })),
    pointers: [...pointers.entries()].map(([id, p]) => ({
      id, tip: p.tip.position.toArray(),
      dir: UP_Y.clone().applyQuaternion(p.ray.quaternion).toArray(),
      hit: p.hit ? p.hit.toArray() : null, length: p.len,
    })),
    meshes: Object.fromEntries([...meshes.entries()].map(([id, m]) => [id, {
      status: m.status, visible: Boolean(m.wrapper && m.wrapper.visible),
      triangles: m.wrapper ? countTriangles(m.wrapper) : 0,
      centre: m.wrapper ? new THREE.Box3().setFromObject(m.wrapper)
        .getCenter(new THREE.Vector3()).toArray() : null }])),
    fps: S.fps || 0, messages: S.messages, coalesced: S.coalesced,
    latency: { wsToPageMs: [...S.wsToPage], frameToPageMs: [...S.frameToPage] },
    errors: [...S.errors],
  };
}
function countTriangles(root) {
  let n = 0;
  root.traverse((o) => {
    if (o.isMesh) n += (o.geometry.index ? o.geometry.index.count : o.geometry.attributes.position.count) / 3;
  });
  return n;
}
function deepFreeze(o) {
  Object.values(o).forEach((v) => { if (v && typeof v === 'object') deepFreeze(v); });
  return Object.freeze(o);
}
Object.defineProperty(window, '__pwbState', {
  get: () => deepFreeze(JSON.parse(JSON.stringify(readScene()))),
  configurable: false,
});
window.__pwbSetView = setView;  // the buttons' action, for scripts taking screenshots
