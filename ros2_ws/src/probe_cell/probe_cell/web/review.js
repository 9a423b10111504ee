// The review page's script: a three.js 3D view of the run and an SVG timeline, driven by
// one time slider. Everything it shows comes from the JSON in #review-data, computed by
// probe_cell/review/view.py (units µm, world frame z up, quaternions [x, y, z, w]).
// Frames are recorded samples; the slider moves along the timeline's axis (0..1), on
// which the approach before the first step is squeezed.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const D = JSON.parse(document.getElementById('review-data').textContent);
const F = D.frames;
const N = F.t.length;
const R = D.object.radius_um || 100;
const SVG = 'http://www.w3.org/2000/svg';
const KIND_COLOURS = { rotate: '#4c72b0', gait: '#dd8452', translate: '#55a868' };
const ROLE = D.roles;
// /diagnostics levels (OK, WARN, ERROR, STALE): the colours of timeline.png's strip.
const HEALTH = D.health || { t: [], x: [], level: [], detail: [] };
const HEALTH_COLOURS = ['#2ca02c', '#ff7f0e', '#d62728', '#7f7f7f'];

const state = { frame: 0, x: 0, playing: false, dirty: true, speed: 1 };
window.reviewState = state;
window.reviewData = D;

// -- helpers ------------------------------------------------------------------------------

function el(tag, attrs = {}, parent = null, ns = null) {
  const node = ns ? document.createElementNS(ns, tag) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

function frameAt(x) {
  // The last frame at or before axis position x (binary search on F.x).
  let lo = 0;
  let hi = N - 1;
  if (x <= F.x[0]) return 0;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (F.x[mid] <= x) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function timeToX(t) {
  const ks = D.warp.t;
  const kx = D.warp.x;
  if (t <= ks[0]) return kx[0];
  for (let i = 1; i < ks.length; i++) {
    if (t <= ks[i]) return kx[i - 1] + (kx[i] - kx[i - 1]) * (t - ks[i - 1]) / (ks[i] - ks[i - 1]);
  }
  return kx[kx.length - 1];
}

function stepText(i) {
  const s = F.step[i];
  const st = F.state[i];
  const n = D.steps.length;
  const names = ['idle', 'executing', 'succeeded', 'cancelled', 'rejected', 'failed'];
  if (st === 1 && s >= 0 && s < n) {
    const step = D.steps[s];
    return `step ${s + 1} / ${n} · ${step.kind} · ${Math.round(100 * F.progress[i])} %`;
  }
  if (st === 1) return 'approach';
  const name = names[st] || `state ${st}`;
  return s >= 0 ? `${name} at step ${s + 1} / ${n}` : name;
}

// -- 3D view ------------------------------------------------------------------------------

const view = document.getElementById('view3d');
let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (err) {
  view.textContent = `The 3D view needs WebGL, which this browser does not offer (${err.message}).`;
  console.error('review: no WebGL:', err.message);
}

const scene = new THREE.Scene();
scene.background = new THREE.Color('#f4f5f7');
const camera = new THREE.PerspectiveCamera(35, 1, R / 100, R * 400);
camera.up.set(0, 0, 1);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8070, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(1, -1.5, 2.5);
scene.add(sun);

// The part, its contact points and friction cones move together, in the object frame.
const objectGroup = new THREE.Group();
scene.add(objectGroup);
const meshGeometry = new THREE.BufferGeometry();
meshGeometry.setAttribute('position', new THREE.Float32BufferAttribute(D.object.positions, 3));
meshGeometry.setIndex(D.object.indices);
meshGeometry.computeVertexNormals();
const partMesh = new THREE.Mesh(
  meshGeometry,
  new THREE.MeshStandardMaterial({
    color: '#c8b27a', metalness: 0.05, roughness: 0.65, flatShading: true, side: THREE.DoubleSide,
  }),
);
partMesh.name = 'part';
objectGroup.add(partMesh);

const contactIndex = new Map(D.contacts.ids.map((id, i) => [id, i]));
const dotGeometry = new THREE.SphereGeometry(R * 0.022, 12, 8);
const dotMaterial = new THREE.MeshStandardMaterial({ color: '#555555' });
const contactDots = D.contacts.points.map((p) => {
  const dot = new THREE.Mesh(dotGeometry, dotMaterial);
  dot.position.set(p[0], p[1], p[2]);
  objectGroup.add(dot);
  return dot;
});

// A cone with its apex at the origin, opening along +axis (three's cones open along -y
// from an apex at +h/2: shift, then turn -y onto the axis).
function coneGeometry(halfAngle, height, segments = 32) {
  const g = new THREE.ConeGeometry(height * Math.tan(halfAngle), height, segments, 1, true);
  g.translate(0, -height / 2, 0);
  return g;
}
function pointAlong(mesh, axis) {
  mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, -1, 0), axis.clone().normalize());
}

const mu = D.mu;
const frictionHeight = R * 0.55;
const frictionCones = D.probes.map((p) => {
  const cone = new THREE.Mesh(
    coneGeometry(Math.atan(mu), frictionHeight, 24),
    new THREE.MeshBasicMaterial({
      color: p.colour, transparent: true, opacity: 0.35, side: THREE.DoubleSide, depthWrite: false,
    }),
  );
  cone.visible = false;
  objectGroup.add(cone);
  return cone;
});

// Probe cones, coloured by role (ROLE.colours); each probe's own colour is on its tip and
// its label.
const probeCones = D.probes.map((p) => {
  const cone = new THREE.Mesh(
    coneGeometry(p.half_angle, p.draw_length_um),
    new THREE.MeshStandardMaterial({ color: ROLE.colours[ROLE.idle], roughness: 0.5, side: THREE.DoubleSide }),
  );
  // Without a plan the probe axes are unknown: tips only.
  cone.visible = Boolean(p.axis);
  if (p.axis) pointAlong(cone, new THREE.Vector3(...p.axis));
  scene.add(cone);
  return cone;
});
function textSprite(text, colour) {
  const canvas = document.createElement('canvas');
  canvas.width = 128;
  canvas.height = 64;
  const ctx = canvas.getContext('2d');
  ctx.font = 'bold 44px sans-serif';
  ctx.textAlign = 'center';
  ctx.textBaseline = 'middle';
  ctx.lineWidth = 8;
  ctx.strokeStyle = 'rgba(255, 255, 255, 0.9)';
  ctx.strokeText(text, 64, 34);
  ctx.fillStyle = colour;
  ctx.fillText(text, 64, 34);
  const texture = new THREE.CanvasTexture(canvas);
  texture.colorSpace = THREE.SRGBColorSpace;
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: texture, depthTest: false }));
  sprite.scale.set(R * 0.5, R * 0.25, 1);
  return sprite;
}
const probeLabels = D.probes.map((p, k) => {
  const label = textSprite(`P${k + 1}`, p.colour);
  label.visible = Boolean(p.axis);
  scene.add(label);
  return label;
});
const tipGeometry = new THREE.SphereGeometry(R * 0.03, 12, 8);
const tipDots = D.probes.map((p) => {
  const dot = new THREE.Mesh(tipGeometry, new THREE.MeshBasicMaterial({ color: p.colour }));
  scene.add(dot);
  return dot;
});

// Force set-points during gait steps: arrows on the object at the contacts, world frame.
const forceScale = D.force_scale_um_per_un; // drawn length of 1 µN [µm]
const forceArrows = D.probes.map((p) => {
  const arrow = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 1, p.colour);
  arrow.visible = false;
  scene.add(arrow);
  return arrow;
});

// The goal pose: a ghost of the part.
if (D.goal) {
  const ghost = new THREE.Mesh(
    meshGeometry,
    new THREE.MeshBasicMaterial({
      color: '#2a9d8f', transparent: true, opacity: 0.18, depthWrite: false, side: THREE.DoubleSide,
    }),
  );
  const edges = new THREE.LineSegments(
    new THREE.EdgesGeometry(meshGeometry, 30),
    new THREE.LineBasicMaterial({ color: '#2a9d8f', transparent: true, opacity: 0.55 }),
  );
  const goal = new THREE.Group();
  goal.add(ghost, edges);
  goal.name = 'goal';
  goal.position.set(...D.goal.position);
  goal.quaternion.set(...D.goal.orientation);
  scene.add(goal);
}

// Where to look: the part where the manipulation starts.
const firstStep = F.step.findIndex((s, i) => s >= 0 && F.state[i] === 1);
const lookFrame = firstStep >= 0 ? firstStep : N - 1;
const target = new THREE.Vector3();
if (F.position) target.set(...F.position[lookFrame]);
else if (F.tips) F.tips[lookFrame].forEach((tip) => target.add(new THREE.Vector3(...tip).multiplyScalar(0.25)));
const gridStep = Math.pow(10, Math.floor(Math.log10(R))) / 2;
const grid = new THREE.GridHelper(gridStep * 24, 24, '#9aa0a6', '#d5d8dc');
grid.rotation.x = Math.PI / 2;
grid.position.set(target.x, target.y, target.z - R * 1.6);
scene.add(grid);
document.getElementById('grid-note').textContent = `grid ${gridStep} µm`;
// Far enough for the part and the drawn cones (about 2 radii around it) to fit the view.
const viewDistance = (2.3 * R) / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2));
camera.position.copy(target).addScaledVector(new THREE.Vector3(0.55, -0.72, 0.42).normalize(), viewDistance);
let controls = null;
if (renderer) {
  view.appendChild(renderer.domElement);
  renderer.domElement.id = 'view3d-canvas';
  controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(target);
  controls.update();
  controls.addEventListener('change', () => { state.dirty = true; });
}

function resize() {
  if (!renderer) return;
  const w = view.clientWidth;
  const h = view.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = `${w}px`;
  renderer.domElement.style.height = `${h}px`;
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  state.dirty = true;
}

// Role by colour (ROLE.colours) and opacity: holding solid, attaching / detaching half,
// idle faint.
const roleOpacity = { [ROLE.holding]: 1.0, [ROLE.moving]: 0.6, [ROLE.idle]: 0.18 };

function showFrame(i) {
  if (F.position) {
    objectGroup.position.set(...F.position[i]);
    objectGroup.quaternion.set(...F.quat[i]);
  }
  objectGroup.visible = Boolean(F.position);
  const roles = F.roles[i];
  const contact = F.contact[i];
  contactDots.forEach((dot) => dot.scale.setScalar(1));
  const step = F.step[i];
  const inGait = F.state[i] === 1 && step >= 0 && step < D.steps.length && D.steps[step].kind === 'gait';
  D.probes.forEach((p, k) => {
    if (F.tips) {
      probeCones[k].position.set(...F.tips[i][k]);
      tipDots[k].position.set(...F.tips[i][k]);
    }
    const role = roles[k] in roleOpacity ? roles[k] : ROLE.idle;
    const m = probeCones[k].material;
    m.color.set(ROLE.colours[role]);
    m.opacity = roleOpacity[role];
    m.transparent = role !== ROLE.holding;
    m.depthWrite = role === ROLE.holding;
    if (F.tips && p.axis) {
      probeLabels[k].position.set(...F.tips[i][k]).addScaledVector(new THREE.Vector3(...p.axis), p.draw_length_um * 0.45);
    }
    const ci = contactIndex.get(contact[k]);
    const fc = frictionCones[k];
    fc.visible = roles[k] === ROLE.holding && F.touching[i][k] && ci !== undefined;
    if (ci !== undefined) {
      contactDots[ci].scale.setScalar(1.8);
      const pt = D.contacts.points[ci];
      fc.position.set(pt[0], pt[1], pt[2]);
      pointAlong(fc, new THREE.Vector3(...D.contacts.normals[ci]));
    }
    const force = inGait ? D.steps[step].forces[k] : null;
    const arrow = forceArrows[k];
    arrow.visible = Boolean(force) && ci !== undefined && Boolean(F.position);
    if (arrow.visible) {
      const f = new THREE.Vector3(...force);
      const mag = f.length();
      const origin = new THREE.Vector3(...D.contacts.points[ci]).applyQuaternion(objectGroup.quaternion)
        .add(objectGroup.position);
      // The arrow ends at the contact: the probe pushes (or pulls) the part there.
      const len = Math.max(mag * forceScale, R * 0.05);
      arrow.position.copy(origin.clone().addScaledVector(f.clone().normalize(), -len));
      arrow.setDirection(f.clone().normalize());
      arrow.setLength(len, len * 0.25, len * 0.15);
    }
  });
  state.dirty = true;
}

// -- info panel ---------------------------------------------------------------------------

const info = document.getElementById('info');
const infoTime = el('div', { class: 'now' }, info);
const infoStep = el('div', { class: 'step' }, info);
const infoHealth = el('div', { class: 'health', id: 'info-health' }, info);
const table = el('table', { class: 'probes' }, info);
el('tr', {}, table).innerHTML = '<th>probe</th><th>role</th><th>contact</th><th>force set-point</th>';
const infoRows = D.probes.map((p, k) => {
  const tr = el('tr', {}, table);
  const cells = [0, 1, 2, 3].map(() => el('td', {}, tr));
  cells[0].innerHTML = `<span class="swatch" style="background:${p.colour}"></span>P${k + 1}`;
  return cells;
});

function healthAt(t) {
  // The health run in force at time t [s] (index), -1 before the first report.
  let k = -1;
  while (k + 1 < HEALTH.t.length && HEALTH.t[k + 1] <= t) k++;
  return k;
}

function showInfo(i) {
  infoTime.textContent = `t = ${F.t[i].toFixed(3)} s`;
  infoStep.textContent = stepText(i);
  if (HEALTH.t.length) {
    const k = healthAt(F.t[i]);
    infoHealth.textContent = k < 0 ? 'health: no report yet' : `health: ${HEALTH.detail[k]}`;
    infoHealth.style.borderLeftColor = k < 0 ? '#ccc' : HEALTH_COLOURS[Math.min(HEALTH.level[k], 3)];
  }
  const step = F.step[i];
  const inStep = F.state[i] === 1 && step >= 0 && step < D.steps.length;
  D.probes.forEach((p, k) => {
    const cells = infoRows[k];
    let role = ROLE.names[F.roles[i][k]];
    if (inStep && F.roles[i][k] === ROLE.moving) {
      const s = D.steps[step];
      role = s.attaching.includes(k + 1) ? 'attaching' : s.detaching.includes(k + 1) ? 'detaching' : role;
    }
    cells[1].textContent = role;
    cells[2].textContent = F.contact[i][k] ? `${F.contact[i][k]}${F.touching[i][k] ? '' : ' (not at it)'}` : '–';
    // "0.913 µN (x, y, z)": the magnitude on one line, the vector below it.
    const text = inStep ? D.steps[step].force_text[k] : '–';
    const cut = text.indexOf(' (');
    cells[3].innerHTML = '';
    el('span', { class: 'mag' }, cells[3]).textContent = cut > 0 ? text.slice(0, cut) : text;
    if (cut > 0) el('span', { class: 'vec' }, cells[3]).textContent = text.slice(cut + 1);
  });
}

// -- timeline (SVG) -----------------------------------------------------------------------

const timeline = document.getElementById('timeline');
let cursor = null;
let plotLeft = 0;
let plotWidth = 1;

function runs(values) {
  // [start, end, value] runs of equal values over the frames.
  const out = [];
  let start = 0;
  for (let i = 1; i <= values.length; i++) {
    if (i === values.length || values[i] !== values[start]) {
      out.push([start, i - 1, values[start]]);
      start = i;
    }
  }
  return out;
}

function drawTimeline() {
  timeline.textContent = '';
  const width = Math.max(timeline.clientWidth, 400);
  plotLeft = 150;
  const right = 16;
  plotWidth = width - plotLeft - right;
  const X = (x) => plotLeft + x * plotWidth;
  const svg = el('svg', { width, id: 'timeline-svg' }, timeline, SVG);
  let y = 6;
  const rowLabel = (text, yy, h) => {
    const t = el('text', { x: 4, y: yy + h / 2 + 4, class: 'row-label' }, svg, SVG);
    t.textContent = text;
  };

  // Step labels, in lanes so that none overlap (widths measured in the browser).
  const steps = D.steps.filter((s) => s.x0 !== null);
  const labels = [];
  const approachEnd = D.warp.t.length === 4 ? D.warp.x[1] : 0;
  if (approachEnd > 0) labels.push({ text: 'approach (squeezed)', x0: 0, x1: approachEnd, colour: '#888', step: null });
  for (const s of steps) labels.push({ text: s.label, x0: s.x0, x1: s.x1, colour: KIND_COLOURS[s.kind] || '#999', step: s });
  const group = el('g', { class: 'step-labels' }, svg, SVG);
  const texts = labels.map((lab) => {
    const t = el('text', { class: 'step-label', 'text-anchor': 'middle', fill: lab.colour }, group, SVG);
    t.textContent = lab.text;
    t.setAttribute('x', X((lab.x0 + lab.x1) / 2));
    return t;
  });
  const widths = texts.map((t) => t.getComputedTextLength());
  const order = labels.map((_, i) => i).sort((a, b) => (X((labels[a].x0 + labels[a].x1) / 2) - widths[a] / 2) - (X((labels[b].x0 + labels[b].x1) / 2) - widths[b] / 2));
  const laneEnd = [];
  const lanes = new Array(labels.length).fill(0);
  for (const i of order) {
    const cx = X((labels[i].x0 + labels[i].x1) / 2);
    const a = cx - widths[i] / 2;
    let lane = laneEnd.findIndex((end) => end + 6 <= a);
    if (lane < 0) { lane = laneEnd.length; laneEnd.push(-Infinity); }
    laneEnd[lane] = a + widths[i];
    lanes[i] = lane;
  }
  const laneH = 15;
  const nLanes = Math.max(laneEnd.length, 1);
  texts.forEach((t, i) => t.setAttribute('y', y + (nLanes - lanes[i]) * laneH - 3));
  rowLabel('steps', y, nLanes * laneH);
  y += nLanes * laneH + 2;

  // Step bands.
  const bandH = 18;
  if (approachEnd > 0) {
    el('rect', { x: X(0), y, width: X(approachEnd) - X(0), height: bandH, class: 'approach' }, svg, SVG);
  }
  for (const s of steps) {
    const r = el('rect', { x: X(s.x0), y, width: Math.max(X(s.x1) - X(s.x0), 1), height: bandH, fill: KIND_COLOURS[s.kind] || '#999', class: 'step-band' }, svg, SVG);
    el('title', {}, r, SVG).textContent = `step ${s.number}: ${s.kind}, ${s.detail} (${s.start_s.toFixed(2)}–${s.end_s.toFixed(2)} s)`;
  }
  y += bandH + 8;

  // Probe roles.
  const roleH = 14;
  D.probes.forEach((p, k) => {
    rowLabel(`P${k + 1} role`, y, roleH);
    el('rect', { x: 62, y: y + 2, width: 10, height: 10, fill: p.colour }, svg, SVG);
    for (const [a, b, role] of runs(F.roles.map((r) => r[k]))) {
      const x0 = X(F.x[a]);
      const x1 = X(b + 1 < N ? F.x[b + 1] : 1);
      const r = el('rect', { x: x0, y, width: Math.max(x1 - x0, 0.5), height: roleH, class: 'role', fill: ROLE.colours[role] || ROLE.colours[ROLE.idle] }, svg, SVG);
      el('title', {}, r, SVG).textContent = `P${k + 1}: ${ROLE.names[role]}`;
    }
    y += roleH + 3;
  });
  y += 6;

  // Force set-points of the gait steps [µN]: one bar per probe inside each gait band.
  const forceH = 56;
  const fmax = Math.max(1.0, ...D.steps.flatMap((s) => s.forces.filter(Boolean).map((f) => Math.hypot(...f))));
  rowLabel('|f| set-point [µN]', y, forceH);
  el('line', { x1: X(0), x2: X(1), y1: y + forceH, y2: y + forceH, class: 'axis' }, svg, SVG);
  for (const v of [0, fmax / 2, fmax]) {
    const ty = y + forceH - (v / fmax) * forceH;
    const t = el('text', { x: plotLeft - 4, y: ty + 3, class: 'tick', 'text-anchor': 'end' }, svg, SVG);
    t.textContent = v.toFixed(2);
    el('line', { x1: X(0), x2: X(1), y1: ty, y2: ty, class: 'gridline' }, svg, SVG);
  }
  for (const s of steps) {
    if (s.kind !== 'gait') continue;
    const w = (X(s.x1) - X(s.x0)) / 4;
    s.forces.forEach((f, k) => {
      if (!f) return;
      const h = (Math.hypot(...f) / fmax) * forceH;
      const r = el('rect', { x: X(s.x0) + k * w + w * 0.1, y: y + forceH - h, width: w * 0.8, height: h, fill: D.probes[k].colour, class: 'force-bar' }, svg, SVG);
      el('title', {}, r, SVG).textContent = `step ${s.number}, P${k + 1}: ${s.force_text[k]}`;
    });
  }
  y += forceH + 10;

  // Orientation: angle to the goal and from the start [°].
  const angH = 70;
  const series = [['to_goal_deg', '#222', ''], ['from_start_deg', '#777', '4 3']].filter(([key]) => D.series[key]);
  if (series.length) {
    const legend = el('text', { x: X(1), y: y + 8, class: 'tick', 'text-anchor': 'end' }, svg, SVG);
    legend.textContent = series.map(([key]) => (key === 'to_goal_deg' ? '—— to goal' : '- - - from start')).join('     ');
    y += 14;
    const amax = Math.max(1, ...series.flatMap(([key]) => D.series[key]));
    rowLabel('angle [°]', y, angH);
    for (const v of [0, amax / 2, amax]) {
      const ty = y + angH - (v / amax) * angH;
      const t = el('text', { x: plotLeft - 4, y: ty + 3, class: 'tick', 'text-anchor': 'end' }, svg, SVG);
      t.textContent = v.toFixed(0);
      el('line', { x1: X(0), x2: X(1), y1: ty, y2: ty, class: 'gridline' }, svg, SVG);
    }
    for (const [key, colour, dash] of series) {
      const pts = D.series[key].map((v, i) => `${X(F.x[i]).toFixed(1)},${(y + angH - (v / amax) * angH).toFixed(1)}`);
      el('polyline', { points: pts.join(' '), fill: 'none', stroke: colour, 'stroke-width': 1.5, 'stroke-dasharray': dash }, svg, SVG);
    }
    y += angH + 8;
  }

  // Health (/diagnostics): from each report on, the worst level of every component's
  // latest status; hover a run for who and why. Nothing before the first report.
  if (HEALTH.t.length) {
    const healthH = 10;
    rowLabel('health', y, healthH);
    HEALTH.x.forEach((x0, k) => {
      const x1 = k + 1 < HEALTH.x.length ? HEALTH.x[k + 1] : 1;
      const r = el('rect', { x: X(x0), y, width: Math.max(X(x1) - X(x0), 0.5), height: healthH, fill: HEALTH_COLOURS[Math.min(HEALTH.level[k], 3)], class: 'health-run', 'data-level': HEALTH.level[k] }, svg, SVG);
      el('title', {}, r, SVG).textContent = `${HEALTH.t[k].toFixed(2)} s: ${HEALTH.detail[k]}`;
    });
    y += healthH + 8;
  }

  // Time axis: ticks at round seconds inside the manipulation, the ends of the squeezed parts.
  el('line', { x1: X(0), x2: X(1), y1: y, y2: y, class: 'axis' }, svg, SVG);
  const t0 = D.warp.t.length === 4 ? D.warp.t[1] : 0;
  const t1 = D.warp.t.length >= 3 ? D.warp.t[D.warp.t.length - 2] : D.end_s;
  const span = Math.max(t1 - t0, 1e-6);
  const raw = span / 8;
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const tick = [1, 2, 5, 10].map((m) => m * mag).find((v) => v >= raw);
  const digits = tick < 1 ? 1 : 0;
  const ticks = [0];
  for (let t = Math.ceil(t0 / tick) * tick; t <= t1 + 1e-9; t += tick) ticks.push(t);
  const endX = X(1);
  let lastX = -Infinity;
  const tickAt = (t, text) => {
    const x = X(timeToX(t));
    el('line', { x1: x, x2: x, y1: y, y2: y + 4, class: 'axis' }, svg, SVG);
    const label = el('text', { x, y: y + 15, class: 'tick', 'text-anchor': 'middle' }, svg, SVG);
    label.textContent = text;
    lastX = x;
  };
  for (const t of [...new Set(ticks.map((v) => +v.toFixed(6)))].sort((a, b) => a - b)) {
    const x = X(timeToX(t));
    // Room for neighbours and for the end of the run, which is always labelled.
    if (x - lastX < 34 || endX - x < 40) continue;
    tickAt(t, t.toFixed(digits));
  }
  tickAt(D.end_s, D.end_s.toFixed(digits + 1));
  const axisLabel = el('text', { x: 4, y: y + 15, class: 'row-label' }, svg, SVG);
  axisLabel.textContent = 'time [s]';
  y += 22;
  svg.setAttribute('height', y);
  cursor = el('line', { y1: 0, y2: y - 22, class: 'cursor' }, svg, SVG);
  const seekFromEvent = (ev) => {
    const box = svg.getBoundingClientRect();
    seek(Math.min(Math.max((ev.clientX - box.left - plotLeft) / plotWidth, 0), 1));
  };
  let dragging = false;
  svg.addEventListener('pointerdown', (ev) => { dragging = true; seekFromEvent(ev); });
  svg.addEventListener('pointermove', (ev) => { if (dragging) seekFromEvent(ev); });
  window.addEventListener('pointerup', () => { dragging = false; });
  placeCursor();
}

function placeCursor() {
  if (!cursor) return;
  const x = plotLeft + state.x * plotWidth;
  cursor.setAttribute('x1', x);
  cursor.setAttribute('x2', x);
}

// -- controls -----------------------------------------------------------------------------

const slider = document.getElementById('slider');
const playButton = document.getElementById('play');
const speedSelect = document.getElementById('speed');

function seek(x, fromSlider = false) {
  state.x = Math.min(Math.max(x, 0), 1);
  const i = frameAt(state.x);
  if (!fromSlider) slider.value = Math.round(state.x * 1000);
  if (i !== state.frame || !state.shown) {
    state.frame = i;
    state.shown = true;
    showFrame(i);
    showInfo(i);
  }
  placeCursor();
}
window.reviewSeek = seek;

slider.addEventListener('input', () => seek(slider.value / 1000, true));
function setPlaying(on) {
  state.playing = on;
  playButton.textContent = on ? '❚❚ pause' : '▶ play';
  if (on && state.x >= 1) seek(0);
}
playButton.addEventListener('click', () => setPlaying(!state.playing));
document.addEventListener('keydown', (ev) => {
  if (ev.target.tagName === 'INPUT' && ev.target.type !== 'range') return;
  if (ev.code === 'Space') { ev.preventDefault(); setPlaying(!state.playing); }
  if (ev.code === 'ArrowRight') seek(F.x[Math.min(state.frame + 1, N - 1)]);
  if (ev.code === 'ArrowLeft') seek(F.x[Math.max(state.frame - 1, 0)]);
});

// Playback speed: real-time multiples inside the manipulation (the squeezed parts pass faster).
const manipRate = (() => {
  const k = D.warp;
  if (k.t.length < 3) return 1 / Math.max(D.end_s, 1e-6);
  const i0 = k.t.length === 4 ? 1 : 0;
  const i1 = k.t.length - 2;
  return (k.x[i1] - k.x[i0]) / Math.max(k.t[i1] - k.t[i0], 1e-6);
})();
const speeds = [0.25, 0.5, 1, 2, 5, 10, 20];
const best = speeds.reduce((a, b) => (Math.abs(Math.log(1 / (b * manipRate) / 15)) < Math.abs(Math.log(1 / (a * manipRate) / 15)) ? b : a));
for (const s of speeds) {
  const opt = el('option', { value: s }, speedSelect);
  opt.textContent = `${s}× real time`;
  if (s === best) opt.selected = true;
}
state.speed = best;
speedSelect.addEventListener('change', () => { state.speed = Number(speedSelect.value); });

document.querySelectorAll('[data-seek-step]').forEach((row) => {
  row.addEventListener('click', () => {
    const s = D.steps[Number(row.dataset.seekStep)];
    if (s.x0 !== null) seek(s.x0 + 1e-9);
    view.scrollIntoView({ behavior: 'smooth', block: 'nearest' });
  });
});

// -- loop ---------------------------------------------------------------------------------

let last = null;
function loop(now) {
  if (state.playing) {
    const dt = last === null ? 0 : (now - last) / 1000;
    seek(state.x + dt * state.speed * manipRate);
    if (state.x >= 1) setPlaying(false);
  }
  last = now;
  if (renderer && state.dirty) {
    renderer.render(scene, camera);
    state.dirty = false;
    state.renders = (state.renders || 0) + 1;
  }
  requestAnimationFrame(loop);
}

resize();
drawTimeline();
seek(firstStep >= 0 ? F.x[firstStep] : 0);
window.addEventListener('resize', () => { resize(); drawTimeline(); });
requestAnimationFrame((now) => {
  loop(now);
  // Ready once a frame has been drawn: the browser test and screenshots wait for this.
  requestAnimationFrame(() => { window.reviewReady = true; });
});
