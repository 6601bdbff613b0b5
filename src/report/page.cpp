// The report's page: HTML, CSS and the JavaScript that builds the tables, plots and viewer from
// the data block. Everything is inline; the Content-Security-Policy forbids every request.
#include "page.hpp"

namespace slampost::report::detail {

namespace {

constexpr const char* kHead = R"html(<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data:">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@TITLE@</title>
<script>
// Self-test hooks first, before any library runs.
window.__st = {errors: [], blocked: []};
window.addEventListener('error', function (e) { __st.errors.push(String(e.message || e)); });
window.addEventListener('unhandledrejection', function (e) { __st.errors.push(String(e.reason)); });
document.addEventListener('securitypolicyviolation', function (e) {
  __st.blocked.push(e.blockedURI + ' (' + e.violatedDirective + ')');
});
(function () {
  var ce = console.error.bind(console);
  console.error = function () { __st.errors.push(Array.prototype.join.call(arguments, ' ')); ce.apply(null, arguments); };
})();
</script>
<style>
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1500px; padding: 0 18px 40px; color: #222; }
h1 { font-size: 22px; margin: 18px 0 4px; } h2 { font-size: 17px; margin: 26px 0 8px; border-bottom: 1px solid #ddd; }
.meta { color: #555; } .warn { background: #fff4d6; border-left: 4px solid #e0a000; padding: 6px 10px; margin: 4px 0; }
.note { color: #666; font-style: italic; }
.renders { display: grid; grid-template-columns: repeat(auto-fill, minmax(440px, 1fr)); gap: 14px; }
figure { margin: 0; } figure img { width: 100%; border: 1px solid #ddd; } figcaption { color: #555; font-size: 13px; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; } td, th { padding: 3px 10px; border-bottom: 1px solid #eee; text-align: right; }
th { background: #f4f4f4; } td:first-child, th:first-child { text-align: left; } td.params, th.params { text-align: left; color: #555; font-size: 12px; }
.better { color: #11772d; } .worse { color: #b3261e; }
.plots { display: grid; grid-template-columns: repeat(auto-fill, minmax(420px, 1fr)); gap: 18px; }
.plot { height: 300px; position: relative; }
#viewer { width: 100%; height: 620px; display: block; border: 1px solid #ccc; background: #fff; }
.controls label { margin-right: 14px; } .controls { margin: 6px 0; }
#grid-img, img.slice { image-rendering: pixelated; border: 1px solid #ccc; max-width: 100%; }
footer { margin-top: 30px; color: #777; font-size: 12px; }
</style>
)html";

constexpr const char* kBody = R"html(
</head>
<body>
<h1>slampost process report</h1>
<div class="meta" id="meta"></div>
<div id="warnings"></div>
<h2>Maps</h2>
<div class="renders" id="renders"></div>
<h2>3D viewer</h2>
<div class="controls" id="toggles"></div>
<div class="controls">
  <label>colour <select id="colour"><option value="height">by height</option><option value="fixed">one colour per cloud</option><option value="error">by distance to the reference</option></select></label>
  <label>point size <input type="range" id="size" min="1" max="8" value="2"></label>
  <span class="note" id="viewer-note"></span>
</div>
<canvas id="viewer"></canvas>
<h2>Metrics</h2>
<table id="metrics"></table>
<h2>Plots</h2>
<div class="plots" id="plots"></div>
<h2>Stages</h2>
<table id="stages"></table>
<div id="grid-section"></div>
<footer id="footer"></footer>
<pre id="selftest" hidden></pre>
)html";

/// Helpers both pages use (after Chart.js): elements, numbers, and a plot in #plots drawn at
/// once (no animation), optionally the full row wide.
constexpr const char* kCommon = R"js(
function el(tag, text, cls) { var e = document.createElement(tag); if (text !== undefined) e.textContent = text; if (cls) e.className = cls; return e; }
function num(x, d) { if (typeof x !== 'number') return x === undefined ? '-' : String(x); if (Number.isInteger(x)) return String(x); return String(Number(x.toPrecision(d || 4))); }
Chart.defaults.animation = false;
Chart.defaults.maintainAspectRatio = false;
function plot(title, config, wide) {
  var box = el('div', undefined, 'plot'); if (wide) box.style.gridColumn = '1 / -1', box.style.height = '440px';
  var c = el('canvas'); box.appendChild(c); document.getElementById('plots').appendChild(box);
  config.options = config.options || {}; config.options.plugins = config.options.plugins || {};
  config.options.plugins.title = {display: true, text: title};
  return new Chart(c, config);
}
)js";

constexpr const char* kMain = R"js(
(function () {
'use strict';
var D = JSON.parse(document.getElementById('data').textContent);
var S = D.summary;
// Metres once aligned to a metric ground truth (or --units m), else the map's own units.
var units = S.units ? S.units : (S.alignment ? 'm' : 'map units');
function get(o, path) { return path.split('.').reduce(function (a, k) { return a && a[k] !== undefined ? a[k] : undefined; }, o); }

// Header, warnings, notes.
var meta = [];
if (S.input) meta.push('map ' + S.input.map + ' (' + S.input.points + ' points)');
if (S.alignment) meta.push('aligned ' + S.alignment.method + ', ' + S.alignment.pairs + ' pairs, APE RMSE ' + num(S.alignment.ape_rmse) + ' m, scale ' + num(S.alignment.scale));
meta.push('config ' + S.config);
meta.push('lengths in ' + units);
var rob = get(S, 'final.planning.robot');
if (rob) meta.push('robot ' + rob.type + ', radius ' + num(rob.radius) + (rob.type === 'ground' ? ', height ' + num(rob.height) + ', camera ' + num(rob.camera_height) + ' above the ground, step ' + num(rob.step) : '') + ' ' + units + ', up ' + S.up);
if (S.seconds_total !== undefined) meta.push(num(S.seconds_total, 3) + ' s');
document.getElementById('meta').textContent = meta.join(' · ');
(S.warnings || []).forEach(function (w) { document.getElementById('warnings').appendChild(el('div', 'warning: ' + w, 'warn')); });
(D.notes || []).forEach(function (w) { document.getElementById('warnings').appendChild(el('div', w, 'note')); });
(get(S, 'robot_setup.notes') || []).forEach(function (w) { document.getElementById('warnings').appendChild(el('div', 'robot: ' + w, 'note')); });

// Renders.
D.renders.forEach(function (r) {
  var f = el('figure'); var img = el('img'); img.src = r.src; img.alt = r.title;
  f.appendChild(img); f.appendChild(el('figcaption', r.title)); document.getElementById('renders').appendChild(f);
});

// Metrics: raw against final; lower or higher is better as marked.
var u = ' (' + units + ')';
var rows = [
  ['points', 'points', 0], ['deviation %', 'deviation_pct', -1], ['accuracy mean' + u, 'accuracy_mean', -1],
  ['completeness mean' + u, 'completeness_mean', -1], ['Chamfer' + u, 'chamfer', -1],
  ['study deviation % (projective)', 'study_deviation.deviation_pct.3', -1],
  ['map points matched (projective)', 'study_deviation.matched_share', 0]];
var taus = get(S, 'final.per_tau') || [];
taus.forEach(function (t, i) {
  rows.push(['precision @ ' + num(t.tau) + ' ' + units, 'per_tau.' + i + '.precision', 1]);
  rows.push(['recall @ ' + num(t.tau) + ' ' + units, 'per_tau.' + i + '.recall', 1]);
  rows.push(['F-score @ ' + num(t.tau) + ' ' + units, 'per_tau.' + i + '.fscore', 1]);
});
rows.push(['occupied voxels', 'planning.occupied_cells', 0], ['false obstacles on path', 'planning.blocked_positions', -1],
  ['occupancy precision', 'planning.precision', 1], ['occupancy recall', 'planning.recall', 1], ['occupancy IoU', 'planning.iou', 1],
  ['plans found', 'planning.plans.found', 1], ['plans hitting the truth', 'planning.plans.colliding_with_truth', -1], ['closest plan to the truth' + u, 'planning.plans.closest_to_truth', 0],
  ['plan / flown length', 'planning.plans.mean_length_ratio', 0]);
var mt = document.getElementById('metrics');
var hr = el('tr'); ['', 'raw map', 'processed'].forEach(function (h) { hr.appendChild(el('th', h)); }); mt.appendChild(hr);
rows.forEach(function (r) {
  var a = get(S.raw, r[1]), b = get(S.final, r[1]);
  if (a === undefined && b === undefined) return;
  // A length ratio of no plan is no ratio: '-' where that map found none.
  if (r[1] === 'planning.plans.mean_length_ratio') {
    if (!get(S.raw, 'planning.plans.found')) a = undefined;
    if (!get(S.final, 'planning.plans.found')) b = undefined;
  }
  var tr = el('tr'); tr.appendChild(el('td', r[0])); tr.appendChild(el('td', num(a)));
  var cls = '';
  if (typeof a === 'number' && typeof b === 'number' && r[2] !== 0 && a !== b) cls = ((b - a) * r[2] > 0) ? 'better' : 'worse';
  tr.appendChild(el('td', num(b), cls)); mt.appendChild(tr);
});

// Stages.
var st = document.getElementById('stages');
var sh = el('tr'); ['stage', 'points in', 'points out', 'removed', 'seconds', 'parameters'].forEach(function (h) { sh.appendChild(el('th', h, h === 'parameters' ? 'params' : '')); }); st.appendChild(sh);
S.stages.forEach(function (s) {
  var tr = el('tr'); tr.appendChild(el('td', s.stage));
  [s.input_points, s.output_points, s.removed, s.seconds].forEach(function (v) { tr.appendChild(el('td', num(v, 3))); });
  var p = Object.keys(s.parameters || {}).map(function (k) { return k + ' ' + num(s.parameters[k]); }).join(', ');
  tr.appendChild(el('td', p, 'params')); st.appendChild(tr);
});

// Plots (Chart.js), drawn at once (no animation).
if (taus.length) {
  var rt = get(S, 'raw.per_tau') || [];
  plot(taus.length > 1 ? 'F-score against tau (' + units + ')' : 'F-score at tau ' + num(taus[0].tau) + ' ' + units, {type: taus.length > 1 ? 'line' : 'bar', data: {labels: taus.map(function (t) { return num(t.tau); }), datasets: [
    {label: 'raw map', data: rt.map(function (t) { return t.fscore; }), borderColor: '#888', backgroundColor: '#888'},
    {label: 'processed', data: taus.map(function (t) { return t.fscore; }), borderColor: '#3060c0', backgroundColor: '#3060c0'}]},
    options: {scales: {y: {min: 0, max: 1, title: {display: true, text: 'F-score'}}, x: {title: {display: true, text: 'tau (' + units + ')'}}}}});
}
plot('Points after each stage', {type: 'bar', data: {labels: S.stages.map(function (s) { return s.stage; }), datasets: [
  {label: 'points out', data: S.stages.map(function (s) { return s.output_points; }), backgroundColor: '#3060c0'},
  {label: 'removed', data: S.stages.map(function (s) { return s.removed; }), backgroundColor: '#dc1e1e'}]},
  options: {scales: {y: {type: 'logarithmic', min: 1, title: {display: true, text: 'points'},
    // up to the power of ten above the largest count, with a labelled tick at every power
    max: Math.pow(10, Math.ceil(Math.log10(Math.max.apply(null, S.stages.map(function (s) { return Math.max(s.output_points, s.removed, 1); })) + 1e-9))),
    ticks: {callback: function (v) { var l = Math.log10(v); return Math.abs(l - Math.round(l)) < 1e-9 ? v.toLocaleString('en-US') : ''; }}}}}});
// The APE of every keyframe after the alignment over time (evo_ape's plot), with its RMSE.
if (D.ape && D.ape.error.length) {
  var rmse = Math.sqrt(D.ape.error.reduce(function (a, e) { return a + e * e; }, 0) / D.ape.error.length);
  plot('APE (translation) of the keyframes after the ' + get(S, 'alignment.method') + ' alignment (m)', {type: 'line',
    data: {labels: D.ape.t.map(function (t) { return num(t, 3); }), datasets: [
      {label: 'APE', data: D.ape.error, borderColor: '#3060c0', backgroundColor: '#3060c0', pointRadius: 0, borderWidth: 1},
      {label: 'RMSE ' + num(rmse, 3) + ' m', data: D.ape.error.map(function () { return rmse; }), borderColor: '#dc1e1e', backgroundColor: '#dc1e1e', pointRadius: 0, borderWidth: 1, borderDash: [6, 4]}]},
    options: {scales: {y: {min: 0, title: {display: true, text: 'APE (m)'}},
      x: {title: {display: true, text: D.ape.by_index ? 'pose' : 'time since the first pose (s)'}, ticks: {maxTicksLimit: 12}}}}}, true);
}
var pr = get(S, 'raw.planning.plans'), pf = get(S, 'final.planning.plans');
if (pr && pf) {  // plans and path positions are counts of different things: one chart each
  var labels = ['plans found'], a = [pr.found], b = [pf.found];
  if (pr.colliding_with_truth !== undefined) { labels.push('hitting the truth'); a.push(pr.colliding_with_truth); b.push(pf.colliding_with_truth); }
  plot('Plans (of ' + pf.pairs + ' start/goal pairs)', {type: 'bar',
    data: {labels: labels, datasets: [{label: 'raw map', data: a, backgroundColor: '#888'}, {label: 'processed', data: b, backgroundColor: '#3060c0'}]},
    options: {scales: {y: {min: 0, max: pf.pairs, title: {display: true, text: 'plans'}}}}});
}
if (get(S, 'final.planning.positions')) {
  plot('False obstacles on the flown path (of ' + get(S, 'final.planning.positions') + ' positions)', {type: 'bar',
    data: {labels: ['positions blocked'], datasets: [{label: 'raw map', data: [get(S, 'raw.planning.blocked_positions')], backgroundColor: '#888'},
      {label: 'processed', data: [get(S, 'final.planning.blocked_positions')], backgroundColor: '#3060c0'}]},
    options: {scales: {y: {min: 0, title: {display: true, text: 'positions'}}}}});
}

// A scale bar under a top-down image of `cells` columns of `res` units shown `px` pixels wide:
// a round length (1, 2 or 5 x 10^k) of about a fifth of the width.
function scaleBar(cells, res, px) {
  var total = cells * res, target = 0.2 * total, p10 = Math.pow(10, Math.floor(Math.log10(target))), len = p10;
  [2, 5].forEach(function (m) { if (m * p10 <= target) len = m * p10; });
  var d = el('div', undefined, 'scalebar'), bar = el('span');
  bar.style.cssText = 'display:inline-block;height:4px;background:#222;vertical-align:middle;margin-right:6px;width:' + Math.round(len / total * px) + 'px';
  d.appendChild(bar); d.appendChild(document.createTextNode(num(len) + ' ' + units));
  return d;
}

// The 2D grid (ground robots).
if (D.grid) {
  var gs = document.getElementById('grid-section');
  gs.appendChild(el('h2', '2D occupancy grid (map.pgm)'));
  gs.appendChild(el('p', D.grid.width + ' x ' + D.grid.height + ' cells of ' + num(D.grid.resolution) + ' ' + units + ': occupied black, free white, unknown grey (the top of the image is the largest v).', 'note'));
  var gi = el('img'); gi.id = 'grid-img'; gi.src = D.grid.src; gi.alt = '2D grid';
  gi.width = Math.min(1200, D.grid.width * Math.max(1, Math.floor(900 / Math.max(D.grid.width, D.grid.height))));
  gs.appendChild(gi); gs.appendChild(scaleBar(D.grid.width, D.grid.resolution, gi.width));
}
if (D.costmap) {
  var cs = document.getElementById('grid-section');
  cs.appendChild(el('h2', 'Nav2 costmap (costmap.pgm, map_server scale mode)'));
  cs.appendChild(el('p', 'Nav2\'s inflation layer over the 2D grid: lethal black, inscribed (within the robot\'s radius ' + num(D.costmap.inscribed_radius) + ') red, inflated costs orange fading to white at the inflation radius ' + num(D.costmap.inflation_radius) + ' (cost_scaling_factor ' + num(D.costmap.cost_scaling_factor) + '); unknown cells count as free (track_unknown_space false). ' + D.costmap.width + ' x ' + D.costmap.height + ' cells of ' + num(D.costmap.resolution) + ' ' + units + '.', 'note'));
  var ci = el('img'); ci.id = 'costmap-img'; ci.src = D.costmap.src; ci.alt = 'Nav2 costmap';
  ci.width = Math.min(1200, D.costmap.width * Math.max(1, Math.floor(900 / Math.max(D.costmap.width, D.costmap.height))));
  cs.appendChild(ci); cs.appendChild(scaleBar(D.costmap.width, D.costmap.resolution, ci.width));
}
if (D.esdf) {
  var es = document.getElementById('grid-section');
  es.appendChild(el('h2', '3D distance field (esdf.bin): the layer of cells holding the path\'s median height (centred at ' + num(D.esdf.at) + ' ' + units + ')'));
  es.appendChild(el('p', 'The distance from each cell of the final octree to the nearest occupied cell (exact Euclidean transform), one cell (' + num(D.esdf.resolution) + ' ' + units + ') thick, seen from above: occupied black, dark red near obstacles to pale yellow at ' + num(D.esdf.shown_max) + ' ' + units + ' and beyond, grey where nothing is occupied.' + (get(S, 'final.planning.plans.min_esdf_distance') !== undefined ? ' The processed map\'s plans come within ' + num(get(S, 'final.planning.plans.min_esdf_distance')) + ' ' + units + ' of an occupied cell.' : ''), 'note'));
  var ei = el('img'); ei.id = 'esdf-img'; ei.src = D.esdf.src; ei.alt = 'ESDF slice';
  ei.width = Math.min(1200, D.esdf.width * Math.max(1, Math.floor(900 / Math.max(D.esdf.width, D.esdf.height))));
  es.appendChild(ei); es.appendChild(scaleBar(D.esdf.width, D.esdf.resolution, ei.width));
}
if (D.slice) {
  var ss = document.getElementById('grid-section');
  ss.appendChild(el('h2', 'OctoMap slice at the path\'s median height (' + num(D.slice.at) + ' ' + units + ')'));
  ss.appendChild(el('p', 'The final octree one cell (' + num(D.slice.resolution) + ' ' + units + ') thick, seen from above: occupied black, free white (carved by the rays), unknown grey.', 'note'));
  var si = el('img'); si.className = 'slice'; si.src = D.slice.src; si.alt = 'OctoMap slice';
  si.width = Math.min(1200, D.slice.width * Math.max(1, Math.floor(900 / Math.max(D.slice.width, D.slice.height))));
  ss.appendChild(si); ss.appendChild(scaleBar(D.slice.width, D.slice.resolution, si.width));
}
document.getElementById('footer').textContent = 'slampost report; three.js (MIT licence, the three.js authors) and Chart.js (MIT licence, Chart.js contributors) embedded from Debian (' + D.assets + ').';

// The 3D viewer (three.js).
function bytes(b64) { var s = atob(b64); var u = new Uint8Array(s.length); for (var i = 0; i < s.length; ++i) u[i] = s.charCodeAt(i); return u; }
function decode(b64) { return new Uint16Array(bytes(b64).buffer); }
// A viewer cloud's (or mesh's) positions: its 16-bit values over its box.
function positions(c) {
  var q = decode(c.q), pos = new Float32Array(q.length);
  for (var i = 0; i < q.length; ++i) pos[i] = c.min[i % 3] + (c.max[i % 3] - c.min[i % 3]) * q[i] / 65535;
  return pos;
}
function ramp(t) {  // blue - green - yellow, as the renders' colour map
  var stops = [[0.267, 0.005, 0.329], [0.229, 0.322, 0.546], [0.128, 0.567, 0.551], [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]];
  t = Math.min(1, Math.max(0, t)) * (stops.length - 1); var i = Math.min(stops.length - 2, Math.floor(t)), f = t - i;
  return [0, 1, 2].map(function (k) { return stops[i][k] * (1 - f) + stops[i + 1][k] * f; });
}
var canvas = document.getElementById('viewer');
var renderer = null;
try { renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: false, preserveDrawingBuffer: true}); }
catch (e) { document.getElementById('viewer-note').textContent = 'no WebGL in this browser: the 3D viewer is off (' + e.message + ')'; }
if (renderer) viewer(renderer);
function viewer(renderer) {
renderer.setPixelRatio(1);
renderer.setClearColor(0xffffff, 1);
var w = canvas.clientWidth || 960, h = canvas.clientHeight || 620;
renderer.setSize(w, h, false);
var scene = new THREE.Scene();
var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
var clouds = D.clouds.map(function (c) {
  var pos = positions(c), n = pos.length / 3;
  if (n && c.name !== 'removed') for (var k2 = 0; k2 < 3; ++k2) { lo[k2] = Math.min(lo[k2], c.min[k2]); hi[k2] = Math.max(hi[k2], c.max[k2]); }
  var g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(pos, 3));
  g.setAttribute('color', new THREE.BufferAttribute(new Float32Array(pos.length), 3));
  var m = new THREE.PointsMaterial({size: 2, sizeAttenuation: false, vertexColors: THREE.VertexColors});
  var p = new THREE.Points(g, m); scene.add(p);
  return {c: c, n: n, pos: pos, values: c.values ? decode(c.values) : null, points: p};
});
if (D.view) { lo = D.view.min.slice(); hi = D.view.max.slice(); }
if (!isFinite(lo[0])) { lo = [-1, -1, -1]; hi = [1, 1, 1]; }
// The up axis (the robot's): heights and the camera's up follow it.
var UPK = D.up ? D.up.axis : 2, UPS = D.up ? D.up.sign : 1;
var hlo = Math.min(UPS * lo[UPK], UPS * hi[UPK]), hhi = Math.max(UPS * lo[UPK], UPS * hi[UPK]);
function colour() {
  var mode = document.getElementById('colour').value;
  clouds.forEach(function (k) {
    var col = k.points.geometry.attributes.color.array, fixed = new THREE.Color(k.c.color);
    for (var i = 0; i < k.n; ++i) {
      var rgb;
      if (mode === 'height' && k.c.name !== 'removed') rgb = ramp((UPS * k.pos[3 * i + UPK] - hlo) / Math.max(1e-30, hhi - hlo));
      else if (mode === 'error' && k.values) rgb = ramp(k.values[i] / 65535);
      else rgb = [fixed.r, fixed.g, fixed.b];
      col[3 * i] = rgb[0]; col[3 * i + 1] = rgb[1]; col[3 * i + 2] = rgb[2];
    }
    k.points.geometry.attributes.color.needsUpdate = true;
  });
}
var line = null;
if (D.trajectory.length > 1) {
  var tp = new Float32Array(D.trajectory.length * 3);
  D.trajectory.forEach(function (p, i) { tp[3 * i] = p[0]; tp[3 * i + 1] = p[1]; tp[3 * i + 2] = p[2]; });
  var tg = new THREE.BufferGeometry(); tg.setAttribute('position', new THREE.BufferAttribute(tp, 3));
  line = new THREE.Line(tg, new THREE.LineBasicMaterial({color: 0x141414})); scene.add(line);
}
// A mesh stage's surface: shaded by its normals (no lights needed), both sides.
var mesh = null;
if (D.mesh) {
  var mg = new THREE.BufferGeometry();
  mg.setAttribute('position', new THREE.BufferAttribute(positions(D.mesh), 3));
  mg.setIndex(new THREE.BufferAttribute(new Uint32Array(bytes(D.mesh.f).buffer), 1));
  mg.computeVertexNormals();
  __st.mesh_triangles = mg.index.count / 3;
  mesh = new THREE.Mesh(mg, new THREE.MeshNormalMaterial({side: THREE.DoubleSide}));
  scene.add(mesh);
}
var centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
var diag = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) || 1;
var camera = new THREE.PerspectiveCamera(50, w / h, diag / 1000, diag * 20);
var upv = [0, 0, 0]; upv[UPK] = UPS; camera.up.set(upv[0], upv[1], upv[2]);
// From above one corner: 0.5 diagonals up, 0.8 across the ground plane.
var off = [0.55 * diag, -0.6 * diag, 0.55 * diag]; off[UPK] = 0.5 * diag * UPS;
camera.position.set(centre.x + off[0], centre.y + off[1], centre.z + off[2]);
camera.lookAt(centre);
var controls = new THREE.OrbitControls(camera, canvas);
controls.target.copy(centre);
controls.update();
function draw() { renderer.render(scene, camera); }
controls.addEventListener('change', draw);
var toggles = document.getElementById('toggles');
clouds.forEach(function (k) {
  var lab = el('label'), box = el('input'); box.type = 'checkbox'; box.checked = k.c.name !== 'raw' && !(mesh && k.c.name === 'final');
  k.points.visible = box.checked;
  box.addEventListener('change', function () { k.points.visible = box.checked; draw(); });
  lab.appendChild(box); lab.appendChild(document.createTextNode(' ' + k.c.name + ' (' + k.n + (k.c.shown < k.c.points ? ' of ' + k.c.points : '') + ')'));
  toggles.appendChild(lab);
});
if (mesh) {
  var mlab = el('label'), mbox = el('input'); mbox.type = 'checkbox'; mbox.checked = true;
  mbox.addEventListener('change', function () { mesh.visible = mbox.checked; draw(); });
  mlab.appendChild(mbox); mlab.appendChild(document.createTextNode(' mesh (' + D.mesh.faces_shown + (D.mesh.faces_shown < D.mesh.faces ? ' of ' + D.mesh.faces : '') + ' triangles)'));
  toggles.appendChild(mlab);
}
if (line) {
  var lab = el('label'), box = el('input'); box.type = 'checkbox'; box.checked = true;
  box.addEventListener('change', function () { line.visible = box.checked; draw(); });
  lab.appendChild(box); lab.appendChild(document.createTextNode(' trajectory')); toggles.appendChild(lab);
}
document.getElementById('colour').addEventListener('change', function () { colour(); draw(); });
document.getElementById('size').addEventListener('input', function (e) {
  clouds.forEach(function (k) { k.points.material.size = Number(e.target.value); }); draw();
});
if (!clouds.some(function (k) { return k.values; })) document.querySelector('#colour option[value=error]').disabled = true;
if (D.stride > 1) document.getElementById('viewer-note').textContent = '1 in ' + D.stride + ' points shown';
window.addEventListener('resize', function () {
  var w2 = canvas.clientWidth, h2 = canvas.clientHeight; renderer.setSize(w2, h2, false);
  camera.aspect = w2 / h2; camera.updateProjectionMatrix(); draw();
});
colour();
draw();
window.__draw = draw;
}

// The self-test (#selftest): what a browser saw, as JSON.
window.addEventListener('load', function () {
  if (location.hash !== '#selftest') return;
  var ink = 0, W = 0, H = 0;
  if (renderer) {
    window.__draw();
    var gl = renderer.getContext(); W = gl.drawingBufferWidth; H = gl.drawingBufferHeight;
    var px = new Uint8Array(W * H * 4); gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, px);
    for (var i = 0; i < W * H; ++i) if (px[4 * i] < 250 || px[4 * i + 1] < 250 || px[4 * i + 2] < 250) ++ink;
  }
  var imgs = Array.prototype.slice.call(document.images);
  var out = {errors: __st.errors, blocked: __st.blocked, viewer_pixels: W * H, viewer_share: ink / Math.max(1, W * H),
    charts: Object.keys(Chart.instances).length, images: imgs.length,
    images_decoded: imgs.filter(function (im) { return im.complete && im.naturalWidth > 0; }).length,
    metrics_rows: document.querySelectorAll('#metrics tr').length, stage_rows: document.querySelectorAll('#stages tr').length,
    mesh_triangles: __st.mesh_triangles || 0};
  var pre = document.getElementById('selftest'); pre.textContent = JSON.stringify(out); pre.hidden = false;
});
})();
)js";

constexpr const char* kSweepBody = R"html(
</head>
<body>
<h1>slampost sweep report</h1>
<div class="meta" id="meta"></div>
<h2>Best per method (the study's table 1)</h2>
<table id="best"></table>
<h2>Plots</h2>
<div class="plots" id="plots"></div>
<h2>Per dataset: raw map and best combination</h2>
<table id="per-dataset"></table>
<h2>Pareto front: deviation % against map points</h2>
<table id="pareto"></table>
<h2>Computations shared</h2>
<table id="counts"></table>
<footer id="footer"></footer>
<pre id="selftest" hidden></pre>
)html";

constexpr const char* kSweepMain = R"js(
(function () {
'use strict';
var D = JSON.parse(document.getElementById('data').textContent);
var S = D.summary, C = D.combinations;
function chain(c) { return c.map(function (s) { return s.method === 'none' ? 'none' : s.method + (s.params && s.params !== '-' ? ' (' + s.params + ')' : ''); }).join(' + '); }
function table(id, head, rows) {
  var t = document.getElementById(id), hr = el('tr');
  head.forEach(function (h) { hr.appendChild(el('th', h, h === 'parameters' ? 'params' : '')); }); t.appendChild(hr);
  rows.forEach(function (r) { var tr = el('tr'); r.forEach(function (v, i) { tr.appendChild(el('td', num(v), i === 1 && head[1] === 'parameters' ? 'params' : '')); }); t.appendChild(tr); });
}
document.getElementById('meta').textContent = C.label.length + ' combinations over ' + S.per_dataset.length +
  ' dataset(s) · objective: ' + S.objective + ' · F-score at tau ' + num(S.tau);
var study = S.best.some(function (e) { return e.study_deviation_pct !== undefined; });
table('best', ['method', 'parameters', 'deviation %', 'F-score', 'Chamfer', 'time s', 'map points', 'datasets'].concat(study ? ['study deviation %'] : []),
  S.best.map(function (e) { var r = [e.method, chain(e.chain), e.deviation_pct, e.fscore, e.chamfer, e.seconds, Math.round(e.points), e.datasets];
    return study ? r.concat([e.study_deviation_pct === undefined ? '-' : e.study_deviation_pct]) : r; }));
table('per-dataset', ['dataset', 'raw points', 'best points', 'raw deviation %', 'best deviation %', 'raw F-score', 'best F-score'],
  S.per_dataset.map(function (p) { return [p.dataset, p.raw_points, p.best_points, p.raw_deviation_pct, p.best_deviation_pct, p.raw_fscore, p.best_fscore]; }));
table('pareto', ['points', 'parameters', 'deviation %', 'F-score'],
  S.pareto.map(function (e) { return [Math.round(e.points), chain(e.chain), e.deviation_pct, e.fscore]; }));
var cn = S.computations; table('counts', ['computation', 'done', 'without sharing'], [
  ['combinations', cn.combinations, cn.combinations], ['filter settings -> distinct point sets', cn.distinct_filter_sets, cn.filter_settings],
  ['upsampling runs', cn.upsample_runs, cn.upsample_naive], ['evaluations', cn.evaluations, cn.evaluation_naive]]);

// Every combination (mean over datasets), the Pareto front and the best; hover names it.
var all = C.label.map(function (l, i) { return {x: C.points[i], y: C.deviation_pct[i], i: i}; });
var front = S.pareto.map(function (e) { return {x: e.points, y: e.deviation_pct, label: chain(e.chain)}; });
var bestIdx = S.best.filter(function (e) { return e.method === 'best combination'; });
var rawIdx = S.best.filter(function (e) { return e.method === 'raw map'; });
plot('Deviation % against map points (every combination, mean over datasets)', {type: 'scatter', data: {datasets: [
  {label: 'combinations', data: all, backgroundColor: 'rgba(120,120,120,0.45)', pointRadius: 2},
  {label: 'Pareto front', data: front, showLine: true, borderColor: '#3060c0', backgroundColor: '#3060c0', pointRadius: 3},
  {label: 'best (' + S.objective + ')', data: bestIdx.map(function (e) { return {x: e.points, y: e.deviation_pct, label: chain(e.chain)}; }), backgroundColor: '#dc1e1e', pointRadius: 6},
  {label: 'raw map', data: rawIdx.map(function (e) { return {x: e.points, y: e.deviation_pct, label: 'raw map'}; }), backgroundColor: '#111', pointRadius: 6, pointStyle: 'triangle'}]},
  options: {scales: {x: {type: 'logarithmic', title: {display: true, text: 'map points'}}, y: {title: {display: true, text: 'deviation %'}}},
    plugins: {tooltip: {callbacks: {label: function (ctx) {
      var p = ctx.raw, lab = p.i !== undefined ? '#' + C.combination[p.i] + ' ' + C.label[p.i] + ', F ' + num(C.fscore[p.i]) : p.label;
      return lab + ': ' + num(p.y) + ' %, ' + Math.round(p.x) + ' points';
    }}}}}}, true);
var ds = S.per_dataset.map(function (p) { return p.dataset; });
plot('Deviation % per dataset: raw map against the best combination', {type: 'line', data: {labels: ds, datasets: [
  {label: 'raw map', data: S.per_dataset.map(function (p) { return p.raw_deviation_pct; }), borderColor: '#888', backgroundColor: '#888'},
  {label: 'best combination', data: S.per_dataset.map(function (p) { return p.best_deviation_pct; }), borderColor: '#3060c0', backgroundColor: '#3060c0'}]},
  options: {scales: {y: {title: {display: true, text: 'deviation %'}}}}});
plot('F-score per dataset at tau ' + num(S.tau), {type: 'line', data: {labels: ds, datasets: [
  {label: 'raw map', data: S.per_dataset.map(function (p) { return p.raw_fscore; }), borderColor: '#888', backgroundColor: '#888'},
  {label: 'best combination', data: S.per_dataset.map(function (p) { return p.best_fscore; }), borderColor: '#3060c0', backgroundColor: '#3060c0'}]},
  options: {scales: {y: {min: 0, max: 1, title: {display: true, text: 'F-score'}}}}});
document.getElementById('footer').textContent = 'slampost sweep report; Chart.js (MIT licence, Chart.js contributors) embedded from Debian (' + D.assets + ').';

window.addEventListener('load', function () {
  if (location.hash !== '#selftest') return;
  var out = {errors: __st.errors, blocked: __st.blocked, charts: Object.keys(Chart.instances).length,
    images: document.images.length,
    images_decoded: Array.prototype.filter.call(document.images, function (im) { return im.complete && im.naturalWidth > 0; }).length,
    best_rows: document.querySelectorAll('#best tr').length, dataset_rows: document.querySelectorAll('#per-dataset tr').length};
  var pre = document.getElementById('selftest'); pre.textContent = JSON.stringify(out); pre.hidden = false;
});
})();
)js";

/// Every "<" of the JSON becomes \u003c (it can only stand inside a JSON string, where the
/// escape means the same): no text of the data (a path, a warning, a dataset's name) can close
/// the script element or start a comment in it.
std::string escape_script(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    if (c == '<')
      out += "\\u003c";
    else
      out += c;
  }
  return out;
}

}  // namespace

namespace {

std::string with_assets(const std::string& data_json) {
  std::string data = data_json;
  // The assets' versions go to the footer through the data block.
  if (!data.empty() && data.back() == '}')
    data.insert(data.size() - 1, ",\"assets\":\"" + std::string(assets_versions()) + "\"");
  return escape_script(data);
}

std::string head(const char* title) {
  std::string h = kHead;
  const std::string key = "@TITLE@";
  h.replace(h.find(key), key.size(), title);
  return h;
}

std::string script(std::string_view js) {
  std::string s = "<script>\n";
  s += js;
  return s + "\n</script>\n";
}

std::string tail(const std::string& data_json, const char* main) {
  return "<script type=\"application/json\" id=\"data\">" + with_assets(data_json) +
         "</script>\n<script>" + main + "</script>\n</body>\n</html>\n";
}

}  // namespace

std::string page(const std::string& data_json) {
  return head("slampost process report") + script(three_js()) + script(orbit_controls_js()) +
         script(chart_js()) + script(kCommon) + kBody + tail(data_json, kMain);
}

std::string sweep_page(const std::string& data_json) {
  return head("slampost sweep report") + script(chart_js()) + script(kCommon) + kSweepBody +
         tail(data_json, kSweepMain);
}

}  // namespace slampost::report::detail
