// setpoint studio: the page.  It sends the controller C(s) (zeros, poles, gain) to
// the server and draws what comes back; every figure, margin and verdict is the
// server's (the library's), the page only turns mouse moves into a new C(s).
"use strict";

const TOKEN = document.querySelector('meta[name="setpoint-token"]').content;
const $ = (id) => document.getElementById(id);
const S = {
  info: null, ctl: null, amplitude: 1, history: [], future: [], selected: null,
  views: null, linear: null, nonlinear: null, pending: false, inflight: false, eventTime: 0,
  dragging: false, locusGain: 1,
};
window.studio = S;                // read by the tests and the benchmark
window.studioTimings = [];        // {event, received, linear, nonlinear}: performance.now() ms
window.studioReady = false;

// ------------------------------------------------------------------ requests
async function api(path, body) {
  const r = await fetch(path, {
    method: body === undefined ? "GET" : "POST",
    headers: { "X-Setpoint-Token": TOKEN, "Content-Type": "application/json" },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const ctype = r.headers.get("Content-Type") || "";
  if (!r.ok) {
    const doc = ctype.includes("json") ? await r.json() : { error: r.statusText };
    throw new Error(doc.error || r.statusText);
  }
  return ctype.includes("json") ? decode(await r.json()) : r.blob();
}

// The server sends each sampled signal as {"f64": base64 doubles}; NaN marks a gap.
function decode(o) {
  if (Array.isArray(o)) return o.map(decode);
  if (o === null || typeof o !== "object") return o;
  if (typeof o.f64 === "string" && Object.keys(o).length === 1) {
    const bin = atob(o.f64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return Array.from(new Float64Array(bytes.buffer), (v) => (Number.isFinite(v) ? v : null));
  }
  const out = {};
  for (const [k, v] of Object.entries(o)) out[k] = decode(v);
  return out;
}

function status(text, error = false) {
  const el = $("status");
  el.textContent = text;
  el.className = error ? "error" : "";
}

function message() { return { controller: S.ctl, amplitude: S.amplitude }; }

// One request at a time; while one runs, edits only mark the state as pending and
// the next request takes the latest.
function schedule(eventTime = performance.now()) {
  S.eventTime = eventTime;
  S.pending = true;
  if (!S.inflight) cycle();
}

async function cycle() {
  S.inflight = true;
  while (S.pending) {
    S.pending = false;
    const t0 = S.eventTime, msg = message();
    const timing = { event: t0 };
    try {
      S.views = await api("/api/views", msg);
      timing.received = performance.now();
      S.locusGain = msg.controller.gain;
      drawViews();
      await Promise.resolve();
      timing.linear = performance.now();
      const steps = await api("/api/steps", msg);
      S.linear = steps.linear; S.nonlinear = steps.nonlinear;
      drawStep(); drawFigures();
      if (steps.nonlinear.skipped) status(steps.nonlinear.skipped, true);
      await Promise.resolve();
      timing.nonlinear = performance.now();
      window.studioTimings.push(timing);
      if (!steps.nonlinear.skipped) status("");
    } catch (err) {
      status(err.message, true);
    }
  }
  S.inflight = false;
  window.studioReady = true;
}

// ------------------------------------------------------------------ edits
const clone = (c) => JSON.parse(JSON.stringify(c));

function commit(next, eventTime) {
  S.history.push(clone(S.ctl));
  S.future = [];
  S.ctl = next;
  refreshEditors();
  schedule(eventTime);
}

function undo() {
  if (!S.history.length) return;
  S.future.push(clone(S.ctl));
  S.ctl = S.history.pop();
  S.selected = null;
  refreshEditors(); schedule();
}

function redo() {
  if (!S.future.length) return;
  S.history.push(clone(S.ctl));
  S.ctl = S.future.pop();
  refreshEditors(); schedule();
}

// The low-frequency (Bode) gain of a root's factor: (s − r) → −r, a pair → |r|².
function dcFactor(r) { return r[1] ? r[0] * r[0] + r[1] * r[1] : -r[0]; }

// A root moved, added or removed keeps the Bode gain of C(s) (as sisotool does):
// the zpk gain takes the change of the factor's value at s = 0.
function rescale(c, list, before, after) {
  const a = before ? dcFactor(before) : 1, b = after ? dcFactor(after) : 1;
  if (!a || !b) return;
  c.gain *= list === "zeros" ? a / b : b / a;
}

function withRoot(list, index, root) {
  const c = clone(S.ctl);
  const old = index === null ? null : c[list][index];
  rescale(c, list, old, root);
  if (index === null) c[list].push(root);
  else if (root === null) c[list].splice(index, 1);
  else c[list][index] = root;
  return c;
}

function crossover() {
  const w = S.views && S.views.margins.crossover_rad_s;
  return w && isFinite(w) ? w : 1;
}

function pair(wn, zeta) { return [-zeta * wn, wn * Math.sqrt(1 - zeta * zeta)]; }

function add(kind) {
  const wc = crossover();
  let c = clone(S.ctl);
  const put = (list, root) => { rescale(c, list, null, root); c[list].push(root); };
  switch (kind) {
    case "integrator": c.poles.push([0, 0]); break;
    case "real-pole": put("poles", [-3 * wc, 0]); break;
    case "real-zero": put("zeros", [-wc / 3, 0]); break;
    case "complex-pole": put("poles", pair(3 * wc, 0.5)); break;
    case "complex-zero": put("zeros", pair(wc / 2, 0.5)); break;
    case "lead": put("zeros", [-wc / 3, 0]); put("poles", [-3 * wc, 0]); break;
    case "lag": put("zeros", [-wc / 10, 0]); put("poles", [-wc / 100, 0]); break;
    case "notch": put("zeros", pair(2 * wc, 0.05)); put("poles", pair(2 * wc, 0.7)); break;
    default: return;
  }
  commit(c);
}

function removeSelected() {
  if (!S.selected) return;
  const { list, index } = S.selected;
  S.selected = null;
  commit(withRoot(list, index, null));
}

// ------------------------------------------------------------------ number text
function fmt(v, digits = 4) {
  if (v === null || v === undefined || !isFinite(v)) return "—";
  return Math.abs(v) >= 1e5 || (Math.abs(v) < 1e-3 && v !== 0) ? v.toExponential(digits - 1)
    : (+v.toPrecision(digits)).toString();
}

function factorText(r) {
  if (r[0] === 0 && r[1] === 0) return "s";
  if (r[1]) return `(s² ${-2 * r[0] >= 0 ? "+" : "−"} ${fmt(Math.abs(2 * r[0]))}s + ${fmt(r[0] ** 2 + r[1] ** 2)})`;
  return `(s ${r[0] <= 0 ? "+" : "−"} ${fmt(Math.abs(r[0]))})`;
}

function controllerText(c) {
  const num = c.zeros.map(factorText).join(""), den = c.poles.map(factorText).join("");
  return `C(s) = ${fmt(c.gain)}${num ? "·" + num : ""}${den ? " / " + den : ""}`;
}

// ------------------------------------------------------------------ plots
let bodeMag, bodePhase, stepPlot, effortPlot, locus, pzmap, nyquist;

function vline(u, x, color, dash = [4, 3]) {
  if (x === null || x === undefined || !isFinite(x)) return;
  const c = u.ctx, px = u.valToPos(x, "x", true);
  c.save(); c.strokeStyle = color; c.setLineDash(dash); c.lineWidth = 1;
  c.beginPath(); c.moveTo(px, u.bbox.top); c.lineTo(px, u.bbox.top + u.bbox.height); c.stroke();
  c.restore();
}

function hline(u, y, color, dash = [4, 3]) {
  if (y === null || y === undefined || !isFinite(y)) return;
  const c = u.ctx, py = u.valToPos(y, "y", true);
  c.save(); c.strokeStyle = color; c.setLineDash(dash); c.lineWidth = 1;
  c.beginPath(); c.moveTo(u.bbox.left, py); c.lineTo(u.bbox.left + u.bbox.width, py); c.stroke();
  c.restore();
}

function band(u, lo, hi, t0, color) {
  const c = u.ctx;
  const y0 = u.valToPos(hi, "y", true), y1 = u.valToPos(lo, "y", true);
  const x0 = Math.max(u.valToPos(t0, "x", true), u.bbox.left), x1 = u.bbox.left + u.bbox.width;
  c.save(); c.fillStyle = color; c.fillRect(x0, y0, x1 - x0, y1 - y0); c.restore();
}

function makePlots() {
  const unit = S.info.time_unit;
  const common = { width: 540, cursor: { drag: { x: false, y: false } }, legend: { show: true } };
  bodeMag = new uPlot({ ...common, height: 190,
    scales: { x: { distr: 3, time: false } },
    series: [{ label: `ω [rad/${unit}]` }, { label: "|L| [dB]", stroke: "#1f5fbf", width: 1.5 }],
    axes: [{}, { label: "dB", size: 50 }],
    hooks: { draw: [(u) => {
      hline(u, 0, "#444", []);
      const m = S.views && S.views.margins;
      if (!m) return;
      vline(u, m.crossover_rad_s, "#c60");
      vline(u, m.phase_crossover_rad_s, "#080");
      drawCorners(u);
    }] } }, [[1], [0]], $("bode-mag"));
  bodePhase = new uPlot({ ...common, height: 170,
    scales: { x: { distr: 3, time: false } },
    series: [{ label: `ω [rad/${unit}]` }, { label: "∠L [°]", stroke: "#1f5fbf", width: 1.5 }],
    axes: [{}, { label: "°", size: 50 }],
    hooks: { draw: [(u) => {
      const [lo, hi] = [u.scales.y.min, u.scales.y.max];
      for (let k = Math.ceil((lo + 180) / 360); -180 + 360 * k <= hi; k++) hline(u, -180 + 360 * k, "#444", []);
      const m = S.views && S.views.margins;
      if (m) { vline(u, m.crossover_rad_s, "#c60"); vline(u, m.phase_crossover_rad_s, "#080"); }
    }] } }, [[1], [0]], $("bode-phase"));
  stepPlot = new uPlot({ ...common, height: 220, scales: { x: { time: false } },
    series: [{ label: `t [${unit}]` }, { label: `linear δ${S.info.output}`, stroke: "#1f5fbf", width: 1.5, spanGaps: true },
             { label: `nonlinear δ${S.info.output}`, stroke: "#d33", width: 1.5, spanGaps: true }],
    axes: [{}, { size: 72, values: (u, vals) => vals.map((v) => fmt(v, 3)) }],
    hooks: { drawClear: [(u) => drawRegions(u)] } }, [[0], [0], [0]], $("step"));
  effortPlot = new uPlot({ ...common, height: 170, scales: { x: { time: false } },
    series: [{ label: `t [${unit}]` }, { label: `linear δ${S.info.input}`, stroke: "#1f5fbf", width: 1.5, spanGaps: true },
             { label: `nonlinear δ${S.info.input}`, stroke: "#d33", width: 1.5, spanGaps: true }],
    axes: [{}, { size: 72, values: (u, vals) => vals.map((v) => fmt(v, 3)) }],
    hooks: { draw: [(u) => { const mc = S.info.requirements.max_control;
      if (mc) { hline(u, mc, "#b00"); hline(u, -mc, "#b00"); } }] } }, [[0], [0], [0]], $("effort"));
  locus = new Plane($("locus"));
  pzmap = new Plane($("pzmap"));
  nyquist = new Plane($("nyquist"));
  nyquist.setView(-2.5, 1.5, -2, 2);
  window.studioViews = { bodeMag, bodePhase, stepPlot, effortPlot, locus, pzmap, nyquist };
  dragGainOnBode();
  for (const p of [locus, pzmap]) { dragRoots(p); p.onZoom = () => drawPlanes(); }
  nyquist.onZoom = () => drawNyquist();
  dragAlongLocus();
}

// The requirement regions: the settling band after T_s and the overshoot line.
function drawRegions(u) {
  const req = S.info.requirements, a = S.amplitude;
  const ts = req.settling_time || 0;
  if (S.info.tracking) {
    const [lo, hi] = [a * (1 - req.band), a * (1 + req.band)].sort((x, y) => x - y);
    band(u, lo, hi, ts, "rgba(0,150,0,0.12)");
    if (req.overshoot !== null) hline(u, a * (1 + Math.sign(a) * req.overshoot), "#b00");
  } else {
    // regulation: back within the band of the peak deviation (the residual's bound)
    const peak = (S.nonlinear && S.nonlinear.peak) || (S.linear && S.linear.peak);
    if (peak) band(u, -req.band * peak, req.band * peak, ts, "rgba(0,150,0,0.12)");
  }
  if (ts) vline(u, ts, "#080", [2, 3]);
}

function joined(kind, key) {
  const l = S.linear, n = S.nonlinear;
  const parts = [l, n].map((c) => (c && c.t.length ? [c.t, c[key]] : [[0], [null]]));
  return uPlot.join(parts);
}

// The corner frequency |r| of each controller root, on the drawn magnitude curve (the
// sample nearest it): a handle to drag along ω.
let corners = [];
function drawCorners(u) {
  corners = [];
  const b = S.views.bode, c = u.ctx;
  for (const list of ["zeros", "poles"]) {
    S.ctl[list].forEach((r, index) => {
      const w = Math.hypot(r[0], r[1]);
      if (!(w > 0) || w < b.w[0] || w > b.w[b.w.length - 1]) return;
      let i = b.w.findIndex((v) => v >= w);
      const x = u.valToPos(w, "x"), y = u.valToPos(b.mag_db[i], "y");
      corners.push({ list, index, x, y });
      c.save(); c.strokeStyle = "#7a2ec0"; c.lineWidth = 2; c.beginPath();
      const px = x * devicePixelRatio + u.bbox.left, py = y * devicePixelRatio + u.bbox.top, d = 5 * devicePixelRatio;
      if (list === "zeros") c.arc(px, py, d, 0, 2 * Math.PI);
      else { c.moveTo(px - d, py - d); c.lineTo(px + d, py + d); c.moveTo(px - d, py + d); c.lineTo(px + d, py - d); }
      c.stroke(); c.restore();
    });
  }
}

function drawStep() {
  stepPlot.setData(joined("step", "y"));
  effortPlot.setData(joined("effort", "u"));
}

function drawViews() {
  const b = S.views.bode, m = S.views.margins, unit = S.info.time_unit;
  $("bode-summary").textContent = `ω_c ${fmt(m.crossover_rad_s)} rad/${unit} · PM ${fmt(m.phase_margin_deg)}° · ` +
    `GM ${fmt(m.gain_margin_db)} dB at ${fmt(m.phase_crossover_rad_s)} rad/${unit} · delay margin ${fmt(m.delay_margin_s)} ${unit}`;
  bodeMag.setData([b.w, b.mag_db]);
  bodePhase.setData([b.w, b.phase_deg]);
  drawPlanes();
  drawNyquist();
  drawFigures();
}

function rootHandles(p, color) {
  for (const list of ["zeros", "poles"]) {
    S.ctl[list].forEach((r, index) => {
      const sel = S.selected && S.selected.list === list && S.selected.index === index;
      const h = { type: "root", list, index, selected: sel };
      p.mark(r[0], r[1], list === "zeros" ? "o" : "x", color, h, 7);
      if (r[1]) p.mark(r[0], -r[1], list === "zeros" ? "o" : "x", color, { ...h, mirror: true }, 7);
    });
  }
}

function drawPlanes() {
  const L = S.views, pl = S.info.plant;
  const cl = L.closed_loop_poles;
  const ctlPts = S.ctl.zeros.concat(S.ctl.poles).flatMap((r) => [r, [r[0], -r[1]]]);
  if (!S.dragging && !locus.zoomed) locus.fit(cl.concat(pl.poles, pl.zeros, ctlPts), 0.25);
  if (!S.dragging && !pzmap.zoomed) pzmap.fit(ctlPts.length ? ctlPts : [[-1, -1], [1, 1]], 0.4);
  locus.clear();
  locus.dots(L.locus.re, L.locus.im, "#8fb3e6");
  for (const z of pl.zeros) locus.mark(z[0], z[1], "o", "#333");
  for (const p of pl.poles) locus.mark(p[0], p[1], "x", "#333");
  rootHandles(locus, "#7a2ec0");
  cl.forEach((p, i) => locus.mark(p[0], p[1], "s", "#d22", { type: "cl", index: i }, 6));
  pzmap.clear();
  rootHandles(pzmap, "#7a2ec0");
}

function drawNyquist() {
  const b = S.views.bode;
  nyquist.clear();
  const t = [...Array(121).keys()].map((i) => (2 * Math.PI * i) / 120);
  nyquist.line(t.map(Math.cos), t.map(Math.sin), "#bbb", 1, [3, 3]);
  nyquist.line(b.re, b.im.map((v) => -v), "#9bb7e0", 1.2);
  nyquist.line(b.re, b.im, "#1f5fbf", 1.5);
  nyquist.mark(-1, 0, "+", "#d22", null, 6);
}

// ------------------------------------------------------------------ dragging
function dragGainOnBode() {
  const over = bodeMag.over;
  let start = null, corner = null;
  over.addEventListener("pointerdown", (e) => {
    corner = corners.find((h) => Math.hypot(h.x - e.offsetX, h.y - e.offsetY) < 8) || null;
    if (corner) {
      over.setPointerCapture(e.pointerId);
      S.history.push(clone(S.ctl)); S.future = [];
      S.dragging = true;
      return;
    }
    // dB per pixel as the axis is now: the axis re-ranges as the curve moves, so the
    // drag reads pixels, not the axis under the pointer
    const perPx = bodeMag.posToVal(e.offsetY + 1, "y") - bodeMag.posToVal(e.offsetY, "y");
    start = { y: e.clientY, perPx, gain: S.ctl.gain, before: clone(S.ctl), moved: false };
    over.setPointerCapture(e.pointerId);
    S.dragging = true;
  });
  over.addEventListener("pointermove", (e) => {
    if (corner) {       // a corner along ω: the root keeps its angle (a pair its damping)
      const old = S.ctl[corner.list][corner.index], w = bodeMag.posToVal(e.offsetX, "x");
      const k = w / Math.hypot(old[0], old[1]);
      if (!(k > 0) || !isFinite(k)) return;
      const c = clone(S.ctl), root = [old[0] * k, old[1] * k];
      rescale(c, corner.list, old, root);
      c[corner.list][corner.index] = root;
      S.ctl = c;
      refreshEditors();
      schedule(e.timeStamp);
      return;
    }
    if (!start) return;
    if (!start.moved) { start.moved = true; S.history.push(start.before); S.future = []; }
    const db = (e.clientY - start.y) * start.perPx;
    S.ctl.gain = start.gain * Math.pow(10, db / 20);
    refreshEditors();
    schedule(e.timeStamp);
  });
  const up = () => {
    const moved = corner || (start && start.moved);
    start = null; corner = null; S.dragging = false;
    if (moved) schedule();
  };
  over.addEventListener("pointerup", up);
  over.addEventListener("pointercancel", up);
}

function dragRoots(p) {
  p.onGrab = (h) => {
    if (h.type !== "root") return;
    S.history.push(clone(S.ctl)); S.future = [];
    S.dragging = true;
  };
  p.onMove = (h, x, y, e) => {
    if (h.type !== "root") return;
    const old = S.ctl[h.list][h.index];
    const scale = Math.max(Math.abs(old[0]), Math.abs(old[1]), 1e-6);
    const root = old[1] ? [x, Math.max(Math.abs(y), 1e-6 * scale)] : [x, 0];
    const c = clone(S.ctl);
    rescale(c, h.list, old, root);
    c[h.list][h.index] = root;
    S.ctl = c;
    refreshEditors();
    schedule(e.timeStamp);
  };
  p.onClick = (h) => {
    if (h.type !== "root") return;
    S.history.pop();
    S.selected = { list: h.list, index: h.index };
    $("remove").disabled = false;
    refreshEditors(); drawPlanes();
  };
  p.onRelease = (h, moved) => {
    S.dragging = false;
    if (moved) schedule();
  };
}

function dragAlongLocus() {
  const prev = { grab: locus.onGrab, move: locus.onMove };
  locus.onGrab = (h, e) => {
    if (h.type === "cl") { S.history.push(clone(S.ctl)); S.future = []; S.dragging = true; }
    else prev.grab(h, e);
  };
  locus.onMove = (h, x, y, e) => {
    if (h.type !== "cl") return prev.move(h, x, y, e);
    const L = S.views.locus, [px, py] = locus.px(x, y);
    let best = -1, bd = Infinity;
    for (let i = 0; i < L.re.length; i++) {
      const [qx, qy] = locus.px(L.re[i], L.im[i]);
      const d = (qx - px) ** 2 + (qy - py) ** 2;
      if (d < bd) { bd = d; best = i; }
    }
    if (best < 0) return;
    S.ctl.gain = S.locusGain * L.factor[best];
    refreshEditors();
    schedule(e.timeStamp);
  };
}

// ------------------------------------------------------------------ tables
function cell(tr, text, attrs = {}) {
  const td = document.createElement("td");
  td.textContent = text;
  for (const [k, v] of Object.entries(attrs)) td.setAttribute(k, v);
  tr.appendChild(td);
  return td;
}

function figureRow(body, label, key, linear, nonlinear, pct = false) {
  const tr = document.createElement("tr");
  cell(tr, label);
  for (const [name, c] of [["linear", linear], ["nonlinear", nonlinear]]) {
    const v = c ? c[key] : null;
    cell(tr, v === null || v === undefined ? "—" : fmt(pct ? 100 * v : v) + (pct ? " %" : ""),
         { id: `fig-${name}-${key}`, "data-value": v === null || v === undefined ? "" : String(v) });
  }
  body.appendChild(tr);
}

function marginRow(body, label, key, value) {
  const tr = document.createElement("tr");
  cell(tr, label);
  const td = cell(tr, fmt(value), { id: `fig-margins-${key}`, "data-value": value === null ? "" : String(value) });
  td.colSpan = 2; td.className = "span";
  body.appendChild(tr);
}

const REQUIREMENTS = { settling_time: "settling time", settled: "settled", overshoot: "overshoot",
  steady_state_error: "steady-state error", residual: "residual", peak_control: "peak |δu|",
  simulation: "simulation ran" };

function verdictRows(body, linear, nonlinear) {
  const names = [];
  for (const c of [linear, nonlinear]) for (const r of (c ? c.requirements : [])) if (!names.includes(r.name)) names.push(r.name);
  for (const name of names) {
    const tr = document.createElement("tr");
    cell(tr, REQUIREMENTS[name] || name);
    for (const [col, c] of [["linear", linear], ["nonlinear", nonlinear]]) {
      const r = c && c.requirements.find((q) => q.name === name);
      const td = cell(tr, r ? (r.holds ? "meets" : "fails") : "—", { id: `req-${col}-${name}` });
      if (r) { td.className = r.holds ? "meets" : "fails"; td.title = r.failure; }
    }
    body.appendChild(tr);
  }
  const tr = document.createElement("tr");
  cell(tr, "meets all");
  for (const [col, c] of [["linear", linear], ["nonlinear", nonlinear]]) {
    const td = cell(tr, c ? (c.skipped ? "not run" : c.meets ? "MEETS" : "FAILS") : "—",
                    { id: `meets-${col}` });
    if (c) { td.className = c.meets ? "meets" : "fails"; td.title = c.skipped || ""; }
  }
  body.appendChild(tr);
}

function drawFigures() {
  const L = S.views;
  if (!L) return;
  const m = L.margins, unit = S.info.time_unit, lin = S.linear, nl = S.nonlinear;
  const body = $("figures").tBodies[0];
  body.textContent = "";
  marginRow(body, `ω_c [rad/${unit}]`, "crossover_rad_s", m.crossover_rad_s);
  marginRow(body, "phase margin [°]", "phase_margin_deg", m.phase_margin_deg);
  marginRow(body, "gain margin [dB]", "gain_margin_db", m.gain_margin_db);
  marginRow(body, `delay margin [${unit}]`, "delay_margin_s", m.delay_margin_s);
  marginRow(body, "sensitivity peak", "sensitivity_peak", m.sensitivity_peak);
  const tr = document.createElement("tr");
  cell(tr, "closed loop");
  const td = cell(tr, L.stable ? "stable" : "UNSTABLE", { id: "fig-stable" });
  td.colSpan = 2; td.className = "span " + (L.stable ? "meets" : "fails");
  body.appendChild(tr);
  if (L.bandwidth) {
    const b = document.createElement("tr");
    cell(b, `bandwidth ≤ ${fmt(L.bandwidth.bound)}`);
    const c = cell(b, L.bandwidth.holds ? "meets" : "fails", { id: "req-bandwidth" });
    c.colSpan = 2; c.className = "span " + (L.bandwidth.holds ? "meets" : "fails");
    body.appendChild(b);
  }
  figureRow(body, `settling time [${unit}]`, "settling_time", lin, nl);
  if (S.info.tracking) {
    figureRow(body, "overshoot", "overshoot", lin, nl, true);
    figureRow(body, "undershoot", "undershoot", lin, nl, true);
  } else {
    figureRow(body, `peak |δ${S.info.output}|`, "peak", lin, nl);
    figureRow(body, "residual / peak", "residual", lin, nl, true);
  }
  figureRow(body, `peak |δ${S.info.input}|`, "peak_control", lin, nl);
  verdictRows(body, lin, nl);
}

function rootRow(body, list, index, r) {
  const tr = document.createElement("tr");
  const sel = S.selected && S.selected.list === list && S.selected.index === index;
  if (sel) tr.className = "selected";
  cell(tr, (list === "zeros" ? "zero" : "pole") + (r[1] ? " pair" : ""));
  for (const k of [0, 1]) {
    const td = document.createElement("td"), input = document.createElement("input");
    input.type = "number"; input.step = "any"; input.value = String(r[k]);
    input.id = `${list}-${index}-${k ? "im" : "re"}`;
    input.addEventListener("change", () => {
      const v = Number(input.value);
      if (!isFinite(v) || (k === 1 && v < 0)) { status("a finite number (Im ≥ 0) is needed", true); return; }
      const root = [...r]; root[k] = v;
      commit(withRoot(list, index, root));
    });
    td.appendChild(input); tr.appendChild(td);
  }
  const td = document.createElement("td"), x = document.createElement("button");
  x.textContent = "✕"; x.title = "remove";
  x.addEventListener("click", () => commit(withRoot(list, index, null)));
  td.appendChild(x); tr.appendChild(td);
  body.appendChild(tr);
}

function refreshEditors() {
  $("controller-text").textContent = controllerText(S.ctl);
  const body = $("roots").tBodies[0];
  body.textContent = "";
  const tr = document.createElement("tr");
  cell(tr, "gain k");
  const td = document.createElement("td"), input = document.createElement("input");
  input.type = "number"; input.step = "any"; input.value = String(S.ctl.gain); input.id = "gain";
  input.addEventListener("change", () => {
    const v = Number(input.value);
    if (!isFinite(v) || v === 0) { status("the gain is a finite number other than 0", true); return; }
    const c = clone(S.ctl); c.gain = v; commit(c);
  });
  td.appendChild(input); td.colSpan = 3; tr.appendChild(td); body.appendChild(tr);
  S.ctl.zeros.forEach((r, i) => rootRow(body, "zeros", i, r));
  S.ctl.poles.forEach((r, i) => rootRow(body, "poles", i, r));
  $("undo").disabled = !S.history.length;
  $("redo").disabled = !S.future.length;
  $("remove").disabled = !S.selected;
}

// ------------------------------------------------------------------ amplitude, actions
function setAmplitude(a, fromSlider) {
  if (!isFinite(a) || a === 0) { status("the step is a finite number other than 0", true); return; }
  S.amplitude = a;
  $("amplitude").value = String(+a.toPrecision(6));
  if (!fromSlider) $("amplitude-slider").value = String(Math.log10(Math.abs(a / S.info.amplitude)));
  schedule();
}

function download(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob); a.download = name;
  document.body.appendChild(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

const stem = () => S.info.file.replace(/\.toml$/i, "");

async function action(label, fn) {
  status(label + "…");
  try { await fn(); } catch (err) { status(err.message, true); }
}

function wire() {
  $("undo").onclick = undo;
  $("redo").onclick = redo;
  $("remove").onclick = removeSelected;
  $("add").onchange = (e) => { add(e.target.value); e.target.value = ""; };
  $("amplitude-slider").oninput = (e) => setAmplitude(S.info.amplitude * Math.pow(10, Number(e.target.value)), true);
  $("amplitude").onchange = (e) => setAmplitude(Number(e.target.value), false);
  $("largest").onclick = () => action("searching the largest step", async () => {
    const r = await api("/api/largest-step", message());
    const el = $("largest-result");
    el.textContent = `largest step that meets: ${fmt(r.amplitude)} (${r.runs} nonlinear runs; ${r.reason})`;
    el.dataset.value = String(r.amplitude);
    status("");
  });
  $("save").onclick = () => action("saving", async () => {
    const r = await api("/api/save", { controller: S.ctl });
    status(`saved to ${r.saved}`);
  });
  $("download-design").onclick = () => action("checking the design", async () => {
    const doc = await api("/api/design", { controller: S.ctl });
    download(new Blob([JSON.stringify(doc, null, 2) + "\n"], { type: "application/json" }), `${stem()}-design.json`);
    status(doc.verdict);
  });
  $("export-report").onclick = () => action("writing the report", async () => {
    download(await api("/api/report", { controller: S.ctl }), `${stem()}-report.zip`);
    status("report exported");
  });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT") return;
    if ((e.ctrlKey || e.metaKey) && e.key === "z") { e.preventDefault(); undo(); }
    else if ((e.ctrlKey || e.metaKey) && (e.key === "y" || e.key === "Z")) { e.preventDefault(); redo(); }
    else if (e.key === "Delete" || e.key === "Backspace") removeSelected();
  });
}

async function main() {
  try {
    S.info = await api("/api/state");
  } catch (err) { status(err.message, true); return; }
  const I = S.info;
  $("title").textContent = `${I.model} — ${I.input} → ${I.output}`;
  document.title = `setpoint studio: ${I.model}`;
  S.ctl = I.controller;
  S.amplitude = I.amplitude;
  $("amplitude").value = String(I.amplitude);
  $("amplitude-slider").value = "0";
  $("inner").textContent = I.kind === "inner-outer" ? `inner loop (kept): Ci(s) = ${I.inner}`
    : I.kind === "series" ? `C(s) acts after the ${I.structure} controller (kept): δu = C(s)·K(s)[r; δy]` : "";
  $("save").disabled = !I.saves_to_model;
  if (!I.saves_to_model) $("save").title = "this structure has no [controller] transfer function; use Design JSON";
  makePlots();
  wire();
  refreshEditors();
  schedule();
}

main();
