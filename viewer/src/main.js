// The preview page of `proxybuild watch --serve`: shows a recipe's last good GLB, reloads it after
// every rebuild (server-sent events from /events) keeping the camera, colours the components by
// role on request, highlights the slots of diagnostics, and says what made a clicked component
// (/api/slot/...). Embedded in an editor's webview it posts the clicked slot and its lines to the
// parent, and highlights a slot the parent names. Its URLs are relative, so the page also works
// behind a path prefix (code-server's port proxy, /proxy/PORT/).
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

export const ROLE_COLOURS = {
  empty_wall: 0xd9cfc1, floor: 0x8d8d8d, flat_roof: 0x5a7d9a, sloped_roof: 0xb5523b,
  opening: 0x7a4e2d, window: 0x5fb3e6, pillar: 0xe0b040, beam: 0x6b3f1f, railing: 0x444444,
  diagonal_brace: 0x9b59b6, pipe: 0x2e8b57, shell: 0xbbbbbb, chimney: 0xc0392b, steps: 0x9e9e9e,
};
const DIAG_COLOURS = { collision: 0xff0000, infeasible: 0xff8800, fallback: 0xffdd00 };
const SKY = 0xcfdde8;

const hooks = { loads: 0, version: -1, modelVersion: -1, error: null, ready: false };
window.__proxybuild = hooks;

const params = new URLSearchParams(location.search);
let recipe = Number(params.get('recipe') || 0);
let view = 'materials';
let state = null;
let model = null;
let outlines = null;
let marks = null;
const outlineOf = new Map(); // slot name → its outline from /api/slot, for a highlight with no component
let fitted = false;
let highlighted = params.get('slot') || null;

const container = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.setSize(container.clientWidth, container.clientHeight);
renderer.outputColorSpace = THREE.SRGBColorSpace;
container.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(SKY);
const camera = new THREE.PerspectiveCamera(40, container.clientWidth / container.clientHeight, 0.1, 5000);
camera.position.set(20, 14, 20);
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;
controls.addEventListener('change', render);

scene.add(new THREE.HemisphereLight(0xeaf2ff, 0x8a7a66, 1.6));
const sun = new THREE.DirectionalLight(0xfff4e0, 2.2);
sun.position.set(-30, 60, 40);
scene.add(sun);
let grid = null;

function render() { renderer.render(scene, camera); }

// The building is centred in the part of the window the panel leaves free: right of it in a wide
// window, below it in a narrow one (an editor's side panel), where the panel runs across the top.
function layout() {
  const w = container.clientWidth, h = container.clientHeight;
  const panel = document.getElementById('panel');
  const wide = w > 640;
  const off = wide ? Math.min(panel.offsetWidth + 16, w / 2) / 2 : 0;
  const offY = wide ? 0 : Math.min(panel.offsetHeight + 16, h / 2) / 2;
  camera.aspect = w / h;
  camera.setViewOffset(w, h, -off, -offY, w, h);
  camera.updateProjectionMatrix();
  renderer.setSize(w, h);
}
layout();

window.addEventListener('resize', () => { layout(); render(); });

// The component a mesh belongs to: the nearest node up whose extras name a slot.
function componentOf(obj) {
  for (let o = obj; o; o = o.parent) if (o.userData && o.userData.slot !== undefined) return o;
  return null;
}
export function slotName(ud) { return `${ud.kind} ${ud.slot}`; }

function meshes(root) {
  const out = [];
  root.traverse((o) => { if (o.isMesh) out.push(o); });
  return out;
}

// Materials of the current view, made once per model: the file's own, by role, with the
// diagnostics' and the highlighted slot's components tinted.
function applyView() {
  if (!model) return;
  const diagSlots = new Map();
  for (const d of (state && state.recipes[recipe] ? state.recipes[recipe].diagnostics : [])) {
    const colour = DIAG_COLOURS[d.code.split('-')[0]] ?? (d.severity === 'error' ? 0xff0000 : null);
    if (colour !== null) for (const s of d.slots) diagSlots.set(s, colour);
  }
  const byRole = {};
  for (const m of meshes(model)) {
    const c = componentOf(m);
    const name = c ? slotName(c.userData) : null;
    let mat = m.userData.original;
    if (view === 'roles' && c) {
      const role = c.userData.role;
      mat = byRole[role] ??= new THREE.MeshStandardMaterial({ color: ROLE_COLOURS[role] ?? 0xff00ff, roughness: 0.8, side: THREE.DoubleSide });
    }
    const tint = name === highlighted ? 0x00c8ff : diagSlots.get(name);
    if (tint !== undefined && tint !== null) {
      mat = mat.clone();
      if (mat.emissive) { mat.emissive = new THREE.Color(tint); mat.emissiveIntensity = 0.8; }
    }
    m.material = mat;
  }
  if (outlines) outlines.visible = view === 'roles';
  drawMarks(diagSlots);
  const legend = document.getElementById('legend');
  legend.hidden = view !== 'roles';
  if (view === 'roles') {
    const present = new Set();
    model.traverse((o) => { if (o.userData && o.userData.role && o.userData.slot !== undefined) present.add(o.userData.role); });
    legend.innerHTML = [...present].sort().map((r) =>
      `<span><i style="background:#${(ROLE_COLOURS[r] ?? 0xff00ff).toString(16).padStart(6, '0')}"></i>${r}</span>`).join('');
  }
  render();
}

// Slots with no component to tint (an infeasible edge, a slot the shown build lacks) are drawn
// as their outline, over everything, in the diagnostic's colour (the highlighted one in cyan).
function drawMarks(diagSlots) {
  if (marks) { marks.parent.remove(marks); marks.traverse((o) => o.geometry && o.geometry.dispose()); marks = null; }
  const root = model.children[0];
  if (!root) return;
  const present = new Set();
  model.traverse((o) => { if (o.userData && o.userData.slot !== undefined) present.add(slotName(o.userData)); });
  const known = (state && state.recipes[recipe] && state.recipes[recipe].marks) || {};
  const want = new Map([...diagSlots].filter(([name]) => !present.has(name)));
  if (highlighted && !present.has(highlighted)) {
    want.set(highlighted, 0x00c8ff);
    if (!known[highlighted] && !outlineOf.has(highlighted)) fetchOutline(highlighted);
  }
  marks = new THREE.Group();
  marks.name = 'proxybuild-marks';
  for (const [name, colour] of want) {
    const line = known[name] ?? outlineOf.get(name);
    if (!line || !line.length) continue;
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(line, 3));
    const m = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: colour, depthTest: false, transparent: true }));
    m.renderOrder = 10;
    m.userData.mark = name;
    marks.add(m);
  }
  root.add(marks);
  hooks.marks = marks.children.map((m) => m.userData.mark);
}

async function fetchOutline(name) {
  const [kind, id] = name.split(' ');
  outlineOf.set(name, null);
  try {
    const res = await fetch(`api/slot/${recipe}/${kind}/${id}`);
    if (res.ok) { const j = await res.json(); if (Array.isArray(j.outline)) outlineOf.set(name, j.outline); }
  } catch (e) { /* no outline: nothing marked */ }
  if (highlighted === name) applyView();
}

// The face slots' outlines (the shell's surfaces as the proxy cut them), shown in the role view.
function buildOutlines(root) {
  const group = new THREE.Group();
  const mat = new THREE.LineBasicMaterial({ color: 0x222222 });
  for (const m of meshes(root)) {
    const c = componentOf(m);
    if (!c || c.userData.kind !== 'face' || !['empty_wall', 'floor', 'flat_roof', 'sloped_roof', 'shell'].includes(c.userData.role)) continue;
    const lines = new THREE.LineSegments(new THREE.EdgesGeometry(m.geometry, 30), mat);
    m.updateWorldMatrix(true, false);
    lines.applyMatrix4(m.matrixWorld);
    group.add(lines);
  }
  return group;
}

function fit(root) {
  const box = new THREE.Box3().setFromObject(root);
  const size = box.getSize(new THREE.Vector3());
  const centre = box.getCenter(new THREE.Vector3());
  const r = Math.max(size.x, size.y, size.z, 1);
  // A tall, narrow window sees less across: step back so the building still fits its width.
  const aspect = container.clientWidth / Math.max(container.clientHeight, 1);
  const k = aspect < 1 ? Math.min(1 / aspect, 2.5) : 1;
  controls.target.copy(centre);
  camera.position.set(centre.x + r * 1.2 * k, centre.y + r * 0.8 * k, centre.z + r * 1.4 * k);
  camera.near = r / 500; camera.far = r * 50; layout();
  controls.update();
}

function placeGrid(root) {
  if (grid) scene.remove(grid);
  const box = new THREE.Box3().setFromObject(root);
  const size = box.getSize(new THREE.Vector3());
  const n = Math.ceil(Math.max(size.x, size.z, 4) * 1.5 / 2) * 2; // metres, even
  grid = new THREE.GridHelper(n, n, 0x667788, 0x9aaabb); // 1 m cells
  grid.position.set(Math.round(box.getCenter(new THREE.Vector3()).x), box.min.y - 0.005, Math.round(box.getCenter(new THREE.Vector3()).z));
  scene.add(grid);
}

const loader = new GLTFLoader();
async function loadModel(url, version) {
  const buf = await (await fetch(url)).arrayBuffer();
  const gltf = await loader.parseAsync(buf, '');
  if (model) { scene.remove(model); }
  if (outlines) { scene.remove(outlines); }
  model = gltf.scene;
  marks = null; // went with the old model
  outlineOf.clear(); // the new build may be on another shell
  for (const m of meshes(model)) m.userData.original = m.material;
  scene.add(model);
  outlines = buildOutlines(model);
  scene.add(outlines);
  placeGrid(model);
  if (!fitted) { fit(model); fitted = true; }
  hooks.modelVersion = version;
  hooks.loads += 1;
  applyView();
}

function escapeHtml(s) { return String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c]); }

function showState() {
  const r = state.recipes[recipe];
  const sel = document.getElementById('recipe');
  sel.innerHTML = state.recipes.map((x) => `<option value="${x.index}"${x.index === recipe ? ' selected' : ''}>${escapeHtml(x.name)}</option>`).join('');
  sel.hidden = state.recipes.length < 2;
  document.getElementById('title').textContent = r ? r.name : 'proxybuild';
  const status = document.getElementById('status');
  if (!r) { status.textContent = 'no such recipe'; return; }
  const errors = r.diagnostics.filter((d) => d.severity === 'error').length;
  status.className = r.built ? '' : 'failed';
  status.textContent = r.built ? `${r.slots} slots → ${r.output ?? ''}` : `not built: ${errors} error(s); showing the last good build`;
  document.getElementById('diags').innerHTML = r.diagnostics.map((d) =>
    `<li class="${d.severity}" data-slots="${escapeHtml(d.slots.join(','))}" data-line="${d.line}">${d.line}:${d.col} ${d.severity}[${escapeHtml(d.code)}] ${escapeHtml(d.message)}</li>`).join('');
}

async function refresh() {
  try {
    state = await (await fetch('api/state')).json();
    hooks.version = state.version;
    showState();
    const r = state.recipes[recipe];
    if (r && r.model && r.model_version !== hooks.modelVersion) await loadModel(r.model, r.model_version);
    else applyView();
    hooks.error = null;
  } catch (e) {
    hooks.error = String(e);
    document.getElementById('status').textContent = `preview error: ${e}`;
  }
  hooks.ready = true;
}

function post(msg) { if (window.parent !== window) window.parent.postMessage(msg, '*'); }

async function showSlot(ud) {
  const name = slotName(ud);
  highlighted = name;
  applyView();
  const el = document.getElementById('slot');
  let info = null;
  try {
    const res = await fetch(`api/slot/${recipe}/${ud.kind}/${ud.slot}`);
    if (res.ok) info = await res.json();
  } catch (e) { /* shown below without it */ }
  const theta = ud.theta_i ? Object.entries(ud.theta_i).map(([k, v]) => `  ${k} = ${JSON.stringify(v)}`).join('\n') : '';
  const lines = info ? info.lines : [];
  el.innerHTML = `<b>${escapeHtml(name)}</b> ${escapeHtml(ud.role)} (p ${Number(ud.role_prob ?? 1).toFixed(3)}${info && info.overridden ? ', overridden' : ''})\n`
    + `asset ${escapeHtml(ud.asset ?? '')}  score ${Number(ud.score ?? 0).toFixed(3)}${ud.fallback ? ' (fallback)' : ''}\n`
    + `θ_i:\n${escapeHtml(theta)}\n`
    + (lines.length ? lines.map((l) => `<span class="line" data-line="${l.line}">line ${l.line}</span>: ${escapeHtml(l.text)}`).join('\n')
      : 'no recipe line sets it')
    + (info && info.diagnostics.length ? '\n' + info.diagnostics.map((d) => `${d.severity}[${escapeHtml(d.code)}] ${escapeHtml(d.message)}`).join('\n') : '');
  hooks.slot = { name, info };
  post({ type: 'proxybuild.slot', recipe: state && state.recipes[recipe] ? state.recipes[recipe].name : null, slot: name, role: ud.role, lines, params: info && Array.isArray(info.params) ? info.params : [] });
}

// A click (not a drag) picks the component under the pointer.
const down = new THREE.Vector2();
renderer.domElement.addEventListener('pointerdown', (e) => down.set(e.clientX, e.clientY));
renderer.domElement.addEventListener('pointerup', (e) => {
  if (!model || down.distanceTo(new THREE.Vector2(e.clientX, e.clientY)) > 4) return;
  const rect = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1, -((e.clientY - rect.top) / rect.height) * 2 + 1);
  const ray = new THREE.Raycaster();
  ray.setFromCamera(ndc, camera);
  const hit = ray.intersectObject(model, true).find((h) => componentOf(h.object));
  if (hit) showSlot(componentOf(hit.object).userData);
});

document.getElementById('slot').addEventListener('click', (e) => {
  const line = e.target.dataset && e.target.dataset.line;
  if (line) post({ type: 'proxybuild.reveal', line: Number(line) });
});
document.getElementById('diags').addEventListener('click', (e) => {
  const li = e.target.closest('li');
  if (li && li.dataset.slots) { highlighted = li.dataset.slots.split(',')[0]; applyView(); }
  if (li) post({ type: 'proxybuild.reveal', line: Number(li.dataset.line) });
});
for (const v of ['materials', 'roles']) {
  document.getElementById(v).addEventListener('click', () => {
    view = v;
    for (const b of ['materials', 'roles']) document.getElementById(b).classList.toggle('on', b === v);
    applyView();
  });
}
document.getElementById('recipe').addEventListener('change', (e) => {
  recipe = Number(e.target.value); outlineOf.clear(); fitted = false; hooks.modelVersion = -1; refresh();
});
// The editor names a slot to highlight (the cursor on a `face 42` line).
window.addEventListener('message', (e) => {
  if (e.data && e.data.type === 'proxybuild.highlight') { highlighted = e.data.slot || null; applyView(); }
});

// The share of the picture that is not sky: how the tests know a building is drawn.
hooks.coverage = () => {
  render();
  const c = document.createElement('canvas');
  c.width = 160; c.height = 120;
  const g = c.getContext('2d');
  g.drawImage(renderer.domElement, 0, 0, c.width, c.height);
  const px = g.getImageData(0, 0, c.width, c.height).data;
  const sky = [(SKY >> 16) & 255, (SKY >> 8) & 255, SKY & 255];
  let other = 0;
  for (let i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - sky[0]) + Math.abs(px[i + 1] - sky[1]) + Math.abs(px[i + 2] - sky[2]) > 24) other++;
  }
  return other / (c.width * c.height);
};
// The first edge slot the model has no component for.
hooks.unbuiltEdge = () => {
  const present = new Set();
  model.traverse((o) => { if (o.userData && o.userData.slot !== undefined) present.add(slotName(o.userData)); });
  for (let i = 0; i < 100000; i++) if (!present.has(`edge ${i}`)) return `edge ${i}`;
  return null;
};
hooks.setView = (v) => document.getElementById(v).click();
// Where the middle of the building is on the page (CSS pixels), to click it.
hooks.centre = () => {
  const c = new THREE.Box3().setFromObject(model).getCenter(new THREE.Vector3()).project(camera);
  const rect = renderer.domElement.getBoundingClientRect();
  return { x: rect.left + (c.x + 1) / 2 * rect.width, y: rect.top + (1 - c.y) / 2 * rect.height };
};

const events = new EventSource('events');
events.onmessage = () => refresh();
refresh();
events.onerror = () => { document.getElementById('status').textContent = 'reconnecting to proxybuild…'; };
render();
