// A small canvas plot of the complex plane (root locus, pole-zero map, Nyquist):
// linear axes with equal scales, marks and curves, and markers that can be dragged.
// It draws what the server computed; it computes nothing but pixel positions.
"use strict";

function niceStep(span, n) {
  const raw = span / Math.max(n, 1), p = Math.pow(10, Math.floor(Math.log10(raw)));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

class Plane {
  constructor(canvas, opts = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.equal = opts.equal !== false;
    this.margin = { l: 46, r: 10, t: 8, b: 26 };
    this.view = { x0: -1, x1: 1, y0: -1, y1: 1 };
    this.handles = [];
    this.drag = null;
    this.onGrab = null; this.onMove = null; this.onRelease = null; this.onClick = null;
    canvas.addEventListener("pointerdown", (e) => this._down(e));
    canvas.addEventListener("pointermove", (e) => this._move(e));
    canvas.addEventListener("pointerup", (e) => this._up(e));
    canvas.addEventListener("pointercancel", (e) => this._up(e));
    canvas.addEventListener("wheel", (e) => this._zoom(e), { passive: false });
    this.onZoom = null;
  }

  // the wheel zooms about the pointer; the view then stays until fit() is called again
  _zoom(e) {
    e.preventDefault();
    const [px, py] = this._pos(e), [x, y] = this.val(px, py), k = Math.exp(e.deltaY * 0.0015);
    const v = this.view;
    this.view = { x0: x + (v.x0 - x) * k, x1: x + (v.x1 - x) * k, y0: y + (v.y0 - y) * k, y1: y + (v.y1 - y) * k };
    this.zoomed = true;
    if (this.onZoom) this.onZoom();
  }

  fit(points, pad = 0.15, minimum = null) {
    let xs = points.map((p) => p[0]).filter(Number.isFinite);
    let ys = points.map((p) => p[1]).filter(Number.isFinite);
    if (minimum) { xs = xs.concat([minimum[0], minimum[1]]); ys = ys.concat([minimum[2], minimum[3]]); }
    if (!xs.length) { xs = [-1, 1]; ys = [-1, 1]; }
    let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
    const sx = Math.max(x1 - x0, 1e-9), sy = Math.max(y1 - y0, 1e-9), s = Math.max(sx, sy);
    x0 -= pad * Math.max(sx, 0.2 * s); x1 += pad * Math.max(sx, 0.2 * s);
    y0 -= pad * Math.max(sy, 0.2 * s); y1 += pad * Math.max(sy, 0.2 * s);
    this.view = { x0, x1, y0, y1 };
    if (this.equal) this._equalize();
  }

  setView(x0, x1, y0, y1) { this.view = { x0, x1, y0, y1 }; if (this.equal) this._equalize(); }

  _equalize() {
    const v = this.view, w = this._w(), h = this._h();
    const k = Math.max((v.x1 - v.x0) / w, (v.y1 - v.y0) / h);
    const cx = (v.x0 + v.x1) / 2, cy = (v.y0 + v.y1) / 2;
    this.view = { x0: cx - k * w / 2, x1: cx + k * w / 2, y0: cy - k * h / 2, y1: cy + k * h / 2 };
  }

  _w() { return this.canvas.width - this.margin.l - this.margin.r; }
  _h() { return this.canvas.height - this.margin.t - this.margin.b; }

  px(x, y) {
    const v = this.view;
    return [this.margin.l + (x - v.x0) / (v.x1 - v.x0) * this._w(),
            this.margin.t + (v.y1 - y) / (v.y1 - v.y0) * this._h()];
  }

  val(px, py) {
    const v = this.view;
    return [v.x0 + (px - this.margin.l) / this._w() * (v.x1 - v.x0),
            v.y1 - (py - this.margin.t) / this._h() * (v.y1 - v.y0)];
  }

  clear() {
    const c = this.ctx, v = this.view;
    c.clearRect(0, 0, this.canvas.width, this.canvas.height);
    c.save();
    c.font = "10px sans-serif"; c.fillStyle = "#555"; c.strokeStyle = "#eee"; c.lineWidth = 1;
    const sx = niceStep(v.x1 - v.x0, 6), sy = niceStep(v.y1 - v.y0, 5);
    c.textAlign = "center";
    for (let x = Math.ceil(v.x0 / sx) * sx; x <= v.x1; x += sx) {
      const [p] = this.px(x, 0);
      c.beginPath(); c.moveTo(p, this.margin.t); c.lineTo(p, this.margin.t + this._h()); c.stroke();
      c.fillText(+x.toPrecision(6) + "", p, this.canvas.height - 10);
    }
    c.textAlign = "right";
    for (let y = Math.ceil(v.y0 / sy) * sy; y <= v.y1; y += sy) {
      const [, q] = this.px(0, y);
      c.beginPath(); c.moveTo(this.margin.l, q); c.lineTo(this.margin.l + this._w(), q); c.stroke();
      c.fillText(+y.toPrecision(6) + "", this.margin.l - 3, q + 3);
    }
    c.strokeStyle = "#999";
    const [ox, oy] = this.px(0, 0);
    c.beginPath(); c.moveTo(ox, this.margin.t); c.lineTo(ox, this.margin.t + this._h());
    c.moveTo(this.margin.l, oy); c.lineTo(this.margin.l + this._w(), oy); c.stroke();
    c.restore();
    this.handles = [];
  }

  _clip(fn) {
    const c = this.ctx;
    c.save(); c.beginPath(); c.rect(this.margin.l, this.margin.t, this._w(), this._h()); c.clip();
    fn(c); c.restore();
  }

  dots(re, im, color, r = 1.3) {
    this._clip((c) => {
      c.fillStyle = color;
      for (let i = 0; i < re.length; i++) {
        const [x, y] = this.px(re[i], im[i]);
        c.fillRect(x - r, y - r, 2 * r, 2 * r);
      }
    });
  }

  line(re, im, color, width = 1.5, dash = []) {
    this._clip((c) => {
      c.strokeStyle = color; c.lineWidth = width; c.setLineDash(dash); c.beginPath();
      for (let i = 0; i < re.length; i++) {
        const [x, y] = this.px(re[i], im[i]);
        i ? c.lineTo(x, y) : c.moveTo(x, y);
      }
      c.stroke();
    });
  }

  // shape: "x" pole, "o" zero, "s" closed-loop pole, "+" a point; handle: drag data or null
  mark(x, y, shape, color, handle = null, size = 6) {
    const [px, py] = this.px(x, y);
    this._clip((c) => {
      c.strokeStyle = color; c.fillStyle = color; c.lineWidth = 2; c.beginPath();
      if (shape === "x") { c.moveTo(px - size, py - size); c.lineTo(px + size, py + size);
        c.moveTo(px - size, py + size); c.lineTo(px + size, py - size); c.stroke(); }
      else if (shape === "o") { c.arc(px, py, size, 0, 2 * Math.PI); c.stroke(); }
      else if (shape === "s") { c.fillRect(px - size / 1.5, py - size / 1.5, size * 1.33, size * 1.33); }
      else { c.moveTo(px - size, py); c.lineTo(px + size, py); c.moveTo(px, py - size);
        c.lineTo(px, py + size); c.stroke(); }
      if (handle && handle.selected) { c.lineWidth = 1; c.strokeRect(px - size - 3, py - size - 3, 2 * size + 6, 2 * size + 6); }
    });
    if (handle) this.handles.push({ ...handle, px, py });
  }

  _pos(e) {
    const r = this.canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * this.canvas.width / r.width,
            (e.clientY - r.top) * this.canvas.height / r.height];
  }

  _down(e) {
    const [px, py] = this._pos(e);
    let best = null, bd = 100;
    for (const h of this.handles) {
      const d = (h.px - px) ** 2 + (h.py - py) ** 2;
      if (d < bd) { bd = d; best = h; }
    }
    if (!best) return;
    this.canvas.setPointerCapture(e.pointerId);
    this.drag = { handle: best, moved: false };
    if (this.onGrab) this.onGrab(best, e);
  }

  _move(e) {
    if (!this.drag) return;
    this.drag.moved = true;
    const [px, py] = this._pos(e);
    const [x, y] = this.val(px, py);
    if (this.onMove) this.onMove(this.drag.handle, x, y, e);
  }

  _up(e) {
    if (!this.drag) return;
    const d = this.drag;
    this.drag = null;
    if (!d.moved && this.onClick) this.onClick(d.handle, e);
    if (this.onRelease) this.onRelease(d.handle, d.moved, e);
  }
}
window.Plane = Plane;
