// nyqvol view: the page. It asks the server (view_command.cpp) for frames: coarse ones while the
// user drags (smaller, at a larger step, one in flight at a time), then one refined to the chosen
// quality; a new interaction sends a new request, which cancels the refinement on the server.
'use strict';

const api = (path) => new URL(path, document.baseURI).toString();  // under /TOKEN/
const $ = (id) => document.getElementById(id);

// What the page shows and sends; window.nyqvolView exposes it to the browser test.
const state = {
  scene: null, az: 30, el: 20, zoom: 1, tf: null, tfName: '', extMax: 1, selected: -1,
  coarseScale: 2, coarseInFlight: false, coarsePending: false, refinePending: false, refineTimer: 0, seq: 0, drawnSeq: 0,
  dragging: false, lastInput: 0, refinedPng: null, overlay: null,
};
const view = {
  frames: 0, coarseFrames: 0, refinedFrames: 0, cancelled: 0, errors: 0, lastKind: '', lastStats: null,
  digest: 0, firstFrameMs: null, firstRefinedMs: null, refineAfterInputMs: null, state, drag: { frames: 0, startMs: 0, endMs: 0 },
  tfPointClient: (i) => tfPointClient(i),
};
window.nyqvolView = view;

const kCoarseBudgetMs = 80;  // a coarse frame should take about this long (its size adapts)

function linearToSrgb(x) { return x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055; }
function srgbToLinear(x) { return x <= 0.04045 ? x / 12.92 : Math.pow((x + 0.055) / 1.055, 2.4); }
function toHex(rgb) {
  return '#' + rgb.map((c) => Math.round(255 * linearToSrgb(Math.min(1, Math.max(0, c))))
    .toString(16).padStart(2, '0')).join('');
}
function fromHex(hex) {
  return [1, 3, 5].map((i) => Math.round(1e4 * srgbToLinear(parseInt(hex.substr(i, 2), 16) / 255)) / 1e4);
}
function setStatus(text, error) {
  $('status').textContent = text;
  $('status').classList.toggle('error', !!error);
}

// ---- the frame requests ----

function size() { return $('size').value.split('x').map(Number); }

function clipPlane() {
  const axis = $('clip-axis').value;
  if (!axis) return null;
  const a = 'xyz'.indexOf(axis[1]), sign = axis[0] === '-' ? -1 : 1;
  const box = state.scene.box, t = Number($('clip-pos').value) / 1000;
  const p0 = box.lo[a] + t * (box.hi[a] - box.lo[a]);
  const n = [0, 0, 0];
  n[a] = sign;
  return [n[0], n[1], n[2], -sign * p0];  // keeps n . p + d >= 0
}

function lightDirection() {
  if ($('headlight').checked) return null;
  const az = Number($('light-az').value) * Math.PI / 180, el = Number($('light-el').value) * Math.PI / 180;
  return [Math.sin(az) * Math.cos(el), Math.sin(el), Math.cos(az) * Math.cos(el)].map((v) => Math.round(v * 1e6) / 1e6);
}

// The sampling of a frame: the chosen one, or for a coarse frame twice its step (half its q). For
// a target SNR the server plans the refined frame; coarse ones take the last plan it chose.
function sampling(coarse) {
  let mode = $('sampling').value, step = Number($('step').value), q = Number($('oversampling').value);
  if (mode === 'target') {
    if (!coarse) return { sampling: 'target', target_snr: Number($('target').value) };
    const plan = state.targetPlan || { mode: 'uniform', step_voxels: 0.5 };
    [mode, step, q] = [plan.mode, plan.step_voxels || step, plan.oversampling || q];
  }
  return coarse ? { sampling: mode, step: Math.min(64, step * 2), oversampling: Math.max(0.0625, q / 2) }
    : { sampling: mode, step, oversampling: q };
}

function frameBody(kind) {
  const [w, h] = size();
  const coarse = kind === 'coarse', s = coarse ? state.coarseScale : 1;
  return {
    azimuth: state.az, elevation: state.el, zoom: state.zoom,
    width: Math.max(1, Math.round(w / s)), height: Math.max(1, Math.round(h / s)),
    ...sampling(coarse),
    shading: $('shading').value, light: lightDirection(), clip_plane: clipPlane(),
    tf: state.tf, tf_name: state.tfName, estimate: coarse ? false : $('estimate').checked,
  };
}

async function post(path, body) {
  return fetch(api(path), { method: 'POST', body: JSON.stringify(body), headers: { 'Content-Type': 'application/json' } });
}

function digest(bytes) {  // FNV-1a of the PNG: lets the test see that the picture changed
  let h = 0x811c9dc5;
  for (let i = 0; i < bytes.length; i++) h = Math.imul(h ^ bytes[i], 0x01000193) >>> 0;
  return h;
}

async function send(kind) {
  const seq = ++state.seq, started = performance.now();
  if (kind === 'coarse') state.coarseInFlight = true;
  try {
    const res = await post('api/render', frameBody(kind));
    if (res.status === 204) { view.cancelled++; return; }  // a newer request took over
    if (!res.ok) { view.errors++; setStatus(await res.text(), true); return; }
    const stats = JSON.parse(res.headers.get('X-Nyqvol-Stats'));
    const blob = await res.blob();
    if (seq < state.drawnSeq) return;  // an older answer arriving late
    state.drawnSeq = seq;
    await draw(blob, kind, stats, performance.now() - started);
  } catch (e) {
    view.errors++;
    setStatus('request failed: ' + e, true);
  } finally {
    if (kind === 'coarse') {
      state.coarseInFlight = false;
      if (state.coarsePending) { state.coarsePending = false; send('coarse'); }
      else if (state.refinePending) { state.refinePending = false; send('refine'); }
    }
  }
}

async function draw(blob, kind, stats, ms) {
  const bitmap = await createImageBitmap(blob);
  const canvas = $('image'), ctx = canvas.getContext('2d');
  ctx.imageSmoothingEnabled = true;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.drawImage(bitmap, 0, 0, canvas.width, canvas.height);
  view.digest = digest(new Uint8Array(await blob.arrayBuffer()));
  view.frames++;
  view.lastKind = kind;
  view.lastStats = stats;
  if (view.firstFrameMs === null) view.firstFrameMs = performance.now();
  if (kind === 'coarse') {
    view.coarseFrames++;
    if (state.dragging) view.drag.frames++;
    // Keep coarse frames near the budget: a smaller image when they are slow, larger when fast.
    if (ms > kCoarseBudgetMs && state.coarseScale < 4) state.coarseScale++;
    else if (ms < kCoarseBudgetMs / 3 && state.coarseScale > 2) state.coarseScale--;
    $('overlay').getContext('2d').clearRect(0, 0, canvas.width, canvas.height);
  } else {
    view.refinedFrames++;
    if (view.firstRefinedMs === null) view.firstRefinedMs = performance.now();
    view.refineAfterInputMs = performance.now() - state.lastInput;
    state.refinedPng = blob;
    if (stats.target) state.targetPlan = stats.target;
    if ($('spp').checked) showSamples();
  }
  showStats(kind, stats, ms);
  setStatus(kind === 'coarse' ? 'coarse frame' : 'refined');
}

function showStats(kind, s, ms) {
  const fixed = (x, n) => (x === undefined || x === null ? '–' : Number(x).toFixed(n));
  $('s-kind').textContent = `${kind} ${s.width}x${s.height} (${Math.round(ms)} ms)`;
  $('s-samples').textContent = (s.samples / 1e6).toFixed(2) + ' M';
  $('s-time').textContent = fixed(s.render_seconds * 1e3, 1) + ' ms' +
    (s.estimate_seconds ? ` + ${fixed(s.estimate_seconds * 1e3, 1)} ms estimate` : '');
  $('s-rate').textContent = fixed(s.samples_per_second / 1e6, 1);
  $('s-step').textContent = (s.target ? `${s.target.plan} for ${s.target.target_db} dB: ` : '') +
    (s.mode === 'uniform' ? fixed(s.step_voxels, 4) : `${s.mode}, mean ${fixed(s.mean_step_voxels, 3)}`);
  $('s-snr').textContent = 'estimated_snr_db' in s ? (s.estimated_snr_db === null ? '∞' : fixed(s.estimated_snr_db, 1) + ' dB') : 'off';
  $('s-spp').textContent = s.rays_hit ? fixed(s.samples / s.rays_hit, 1) + ' mean' : '–';
  const d = view.drag;
  if (d.endMs > d.startMs && d.frames) $('s-fps').textContent = (1000 * d.frames / (d.endMs - d.startMs)).toFixed(1) + ' frames/s';
}

// A change of the view or the options: a coarse frame now, the refined one when input stops
// (at once when `final`, the end of a drag; else after a pause, as for the wheel and sliders).
function changed(final) {
  state.lastInput = performance.now();
  clearTimeout(state.refineTimer);
  state.refinePending = false;
  if (final) {
    state.coarsePending = false;
    refine();
    return;
  }
  if (state.coarseInFlight) state.coarsePending = true;
  else send('coarse');
  if (!state.dragging) state.refineTimer = setTimeout(refine, 150);
}

// The refined frame, after the coarse one in flight (which it would otherwise cancel) comes back.
function refine() {
  if (state.coarseInFlight) state.refinePending = true;
  else send('refine');
}

// ---- samples per pixel ----

async function showSamples() {
  const ctx = $('overlay').getContext('2d'), canvas = $('overlay');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!$('spp').checked) return;
  const res = await post('api/samples', frameBody('refine'));
  if (!res.ok) { setStatus(await res.text(), true); return; }
  const map = await res.json();
  const cw = canvas.width / map.columns, ch = canvas.height / map.rows;
  for (let r = 0; r < map.rows; r++) {
    for (let c = 0; c < map.columns; c++) {
      const t = map.max ? map.samples[r * map.columns + c] / map.max : 0;
      ctx.fillStyle = `hsla(${240 - 240 * t}, 90%, 50%, ${t > 0 ? 0.55 : 0})`;
      ctx.fillRect(c * cw, r * ch, Math.ceil(cw), Math.ceil(ch));
    }
  }
  $('s-spp').textContent = `≤ ${map.max} per ray (red)`;
}

// ---- orbit and zoom ----

function installOrbit() {
  const frame = $('frame');
  let last = null;
  frame.addEventListener('pointerdown', (e) => {
    last = [e.clientX, e.clientY];
    state.dragging = true;
    frame.classList.add('dragging');
    frame.setPointerCapture(e.pointerId);
    view.drag = { frames: 0, startMs: performance.now(), endMs: 0 };
  });
  frame.addEventListener('pointermove', (e) => {
    if (!last) return;
    state.az -= 0.4 * (e.clientX - last[0]);
    state.el = Math.max(-89, Math.min(89, state.el + 0.4 * (e.clientY - last[1])));
    last = [e.clientX, e.clientY];
    view.drag.endMs = performance.now();
    changed();
  });
  const end = () => {
    if (!last) return;
    last = null;
    state.dragging = false;
    frame.classList.remove('dragging');
    changed(true);
  };
  frame.addEventListener('pointerup', end);
  frame.addEventListener('pointercancel', end);
  frame.addEventListener('wheel', (e) => {
    e.preventDefault();
    state.zoom = Math.max(0.05, Math.min(50, state.zoom * Math.exp(-0.0015 * e.deltaY)));
    changed();
  }, { passive: false });
}

// ---- the transfer-function editor: points over the volume's histogram ----

const tfPad = { left: 6, right: 6, top: 6, bottom: 22 };  // the bottom strip shows the colours

function tfAxis() {  // the value axis: the volume's range and the function's domain together
  const r = state.scene.range, d = state.tf.domain;
  return [Math.min(r[0], d[0]), Math.max(r[1], d[1])];
}
function tfToCanvas(p) {
  const c = $('tf'), [lo, hi] = tfAxis();
  const w = c.width - tfPad.left - tfPad.right, h = c.height - tfPad.top - tfPad.bottom;
  return [tfPad.left + (p.value - lo) / (hi - lo) * w, tfPad.top + (1 - Math.min(1, p.extinction / state.extMax)) * h];
}
function tfFromCanvas(x, y) {
  const c = $('tf'), [lo, hi] = tfAxis();
  const w = c.width - tfPad.left - tfPad.right, h = c.height - tfPad.top - tfPad.bottom;
  const t = Math.max(0, Math.min(1, (x - tfPad.left) / w)), e = Math.max(0, Math.min(1, 1 - (y - tfPad.top) / h));
  return { value: lo + t * (hi - lo), extinction: e * state.extMax };
}
function tfPointClient(i) {  // a point's position in the page (for the browser test)
  const [x, y] = tfToCanvas(state.tf.points[i]), r = $('tf').getBoundingClientRect();
  return [r.left + x * r.width / $('tf').width, r.top + y * r.height / $('tf').height];
}

function drawTf() {
  const c = $('tf'), ctx = c.getContext('2d'), hist = state.scene.histogram, [lo, hi] = tfAxis();
  const h = c.height - tfPad.top - tfPad.bottom, w = c.width - tfPad.left - tfPad.right;
  ctx.clearRect(0, 0, c.width, c.height);
  const most = Math.log1p(Math.max(1, ...hist.counts));
  ctx.fillStyle = '#3a404a';
  hist.counts.forEach((n, i) => {
    const v0 = hist.lo + (hist.hi - hist.lo) * i / hist.counts.length;
    const v1 = hist.lo + (hist.hi - hist.lo) * (i + 1) / hist.counts.length;
    const x0 = tfPad.left + (v0 - lo) / (hi - lo) * w, x1 = tfPad.left + (v1 - lo) / (hi - lo) * w;
    const bh = Math.log1p(n) / most * h;
    ctx.fillRect(x0, tfPad.top + h - bh, Math.max(1, x1 - x0), bh);
  });
  const pts = state.tf.points;
  const grad = ctx.createLinearGradient(tfPad.left, 0, tfPad.left + w, 0);
  for (const p of pts) grad.addColorStop(Math.max(0, Math.min(1, (p.value - lo) / (hi - lo))), toHex(p.color));
  ctx.fillStyle = grad;
  ctx.fillRect(tfPad.left, c.height - tfPad.bottom + 6, w, tfPad.bottom - 8);
  ctx.strokeStyle = '#e8e8e8';
  ctx.beginPath();
  pts.forEach((p, i) => { const [x, y] = tfToCanvas(p); if (i) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
  ctx.stroke();
  pts.forEach((p, i) => {
    const [x, y] = tfToCanvas(p);
    ctx.beginPath();
    ctx.arc(x, y, i === state.selected ? 6 : 4.5, 0, 2 * Math.PI);
    ctx.fillStyle = toHex(p.color);
    ctx.fill();
    ctx.strokeStyle = i === state.selected ? '#fff' : '#000';
    ctx.stroke();
  });
}

function showSelected() {
  const p = state.tf.points[state.selected];
  for (const id of ['pt-value', 'pt-ext', 'pt-color']) $(id).disabled = !p;
  if (!p) return;
  $('pt-value').value = +p.value.toFixed(4);
  $('pt-ext').value = +p.extinction.toFixed(4);
  $('pt-color').value = toHex(p.color);
}

function tfEdited() {
  drawTf();
  showSelected();
  changed();
}

function colorAt(value) {  // the function's colour at a value (for a new point)
  const pts = state.tf.points;
  if (value <= pts[0].value) return pts[0].color.slice();
  for (let i = 1; i < pts.length; i++) {
    if (value <= pts[i].value) {
      const t = (value - pts[i - 1].value) / Math.max(1e-12, pts[i].value - pts[i - 1].value);
      return pts[i].color.map((c, k) => Math.round(1e4 * (pts[i - 1].color[k] + t * (c - pts[i - 1].color[k]))) / 1e4);
    }
  }
  return pts[pts.length - 1].color.slice();
}

function movePoint(i, value, extinction) {  // keeps the points sorted: a point stays between its neighbours
  const pts = state.tf.points;
  const lo = i > 0 ? pts[i - 1].value : -Infinity, hi = i + 1 < pts.length ? pts[i + 1].value : Infinity;
  pts[i].value = Math.round(1e4 * Math.max(lo, Math.min(hi, value))) / 1e4;
  pts[i].extinction = Math.round(1e4 * Math.max(0, extinction)) / 1e4;
}

function installTfEditor() {
  const c = $('tf');
  let dragging = -1;
  const local = (e) => { const r = c.getBoundingClientRect(); return [(e.clientX - r.left) * c.width / r.width, (e.clientY - r.top) * c.height / r.height]; };
  const hit = (x, y) => state.tf.points.findIndex((p) => { const [px, py] = tfToCanvas(p); return Math.hypot(px - x, py - y) < 8; });
  c.addEventListener('contextmenu', (e) => e.preventDefault());
  c.addEventListener('pointerdown', (e) => {
    const [x, y] = local(e);
    let i = hit(x, y);
    if (e.button === 2) {  // right button: remove the point (one stays)
      if (i >= 0 && state.tf.points.length > 1) { state.tf.points.splice(i, 1); state.selected = -1; tfEdited(); }
      return;
    }
    if (i < 0) {
      const p = tfFromCanvas(x, y);
      i = state.tf.points.findIndex((q) => q.value > p.value);
      if (i < 0) i = state.tf.points.length;
      state.tf.points.splice(i, 0, { value: p.value, color: colorAt(p.value), extinction: p.extinction });
      movePoint(i, p.value, p.extinction);
    }
    state.selected = dragging = i;
    c.setPointerCapture(e.pointerId);
    state.dragging = true;
    tfEdited();
  });
  c.addEventListener('pointermove', (e) => {
    if (dragging < 0) return;
    const [x, y] = local(e), p = tfFromCanvas(x, y);
    movePoint(dragging, p.value, p.extinction);
    tfEdited();
  });
  const end = () => { if (dragging < 0) return; dragging = -1; state.dragging = false; changed(true); };
  c.addEventListener('pointerup', end);
  c.addEventListener('pointercancel', end);
  $('pt-value').addEventListener('change', () => { const p = state.tf.points[state.selected]; movePoint(state.selected, Number($('pt-value').value), p.extinction); tfEdited(); });
  $('pt-ext').addEventListener('change', () => { const p = state.tf.points[state.selected]; movePoint(state.selected, p.value, Number($('pt-ext').value)); tfEdited(); });
  $('pt-color').addEventListener('input', () => { state.tf.points[state.selected].color = fromHex($('pt-color').value); tfEdited(); });
  $('ext-max').addEventListener('change', () => { state.extMax = Math.max(1e-3, Number($('ext-max').value) || 1); drawTf(); });
}

function setTf(tf, name) {
  if (!tf || !Array.isArray(tf.points) || !tf.points.length || !Array.isArray(tf.domain)) {
    setStatus('not a transfer function: it needs "domain" and "points"', true);
    return;
  }
  state.tf = tf;
  state.tfName = name || '';
  state.selected = -1;
  state.extMax = Math.max(1e-3, ...tf.points.map((p) => p.extinction)) * 1.1;
  $('ext-max').value = +state.extMax.toFixed(3);
  if ([...$('preset').options].some((o) => o.value === name)) $('preset').value = name;
  if (tf.shading && $('shading').value === 'off') $('shading').value = 'auto';
  tfEdited();
}

function download(blob, name) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(blob);
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

function installTfFiles() {
  $('preset').addEventListener('change', async () => {
    const name = $('preset').value, res = await fetch(api('api/preset?name=' + encodeURIComponent(name)));
    if (!res.ok) { setStatus(await res.text(), true); return; }
    setTf(await res.json(), name);
  });
  $('tf-save').addEventListener('click', () => {
    download(new Blob([JSON.stringify(state.tf, null, 1) + '\n'], { type: 'application/json' }), (state.tfName || 'view_tf') + '.json');
  });
  $('tf-load').addEventListener('click', () => $('tf-file').click());
  $('tf-file').addEventListener('change', async () => {
    const file = $('tf-file').files[0];
    if (!file) return;
    try { setTf(JSON.parse(await file.text()), ''); } catch (e) { setStatus(file.name + ': not JSON (' + e.message + ')', true); }
    $('tf-file').value = '';
  });
}

// ---- the other controls, and the start ----

function installControls() {
  for (const id of ['shading', 'headlight', 'light-az', 'light-el', 'clip-axis', 'clip-pos', 'sampling', 'step', 'oversampling', 'target', 'estimate', 'size']) {
    $(id).addEventListener(id === 'light-az' || id === 'light-el' || id === 'clip-pos' ? 'input' : 'change', () => {
      if (id === 'size') resizeCanvases();
      if (id === 'light-az' || id === 'light-el') $('headlight').checked = false;  // moving the light leaves the headlight
      changed();
    });
  }
  $('spp').addEventListener('change', showSamples);
  $('save-image').addEventListener('click', () => { if (state.refinedPng) download(state.refinedPng, 'view.png'); });
  $('copy-command').addEventListener('click', async () => {
    const res = await post('api/command', frameBody('refine')), text = await res.text();
    if (!res.ok) { setStatus(text, true); return; }
    $('command').hidden = false;
    $('command').value = text;
    try { await navigator.clipboard.writeText(text); setStatus('command line copied'); } catch (e) { $('command').select(); setStatus('select the command below and copy it'); }
  });
}

function resizeCanvases() {
  const [w, h] = size();
  for (const id of ['image', 'overlay']) { $(id).width = w; $(id).height = h; }
}

async function start() {
  const res = await fetch(api('api/scene'));
  if (!res.ok) { setStatus(await res.text(), true); return; }
  const scene = state.scene = await res.json();
  $('title').textContent = `${scene.volume} (${scene.dims.join('x')})`;
  document.title = 'nyqvol view: ' + scene.volume;
  state.az = scene.view.azimuth;
  state.el = scene.view.elevation;
  const sizes = new Set([`${scene.size[0]}x${scene.size[1]}`, '256x256', '384x384', '512x512', '768x768']);
  for (const s of sizes) $('size').add(new Option(s, s));
  $('size').value = `${scene.size[0]}x${scene.size[1]}`;
  resizeCanvases();
  for (const p of scene.presets) $('preset').add(new Option(p, p));
  $('sampling').value = scene.sampling.sampling;
  $('step').value = scene.sampling.step;
  $('oversampling').value = scene.sampling.oversampling;
  $('target').value = scene.sampling.target_snr;
  $('estimate').checked = scene.sampling.estimate;
  $('shading').value = scene.shading === 'on' || scene.shading === 'off' ? scene.shading : 'auto';
  installOrbit();
  installTfEditor();
  installTfFiles();
  installControls();
  state.lastInput = performance.now();
  setTf(scene.tf, scene.tf_name);  // draws the editor and asks for the first frames
}

start();
