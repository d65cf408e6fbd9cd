/* A small SVG time-series chart for the operator console (no library, no CDN).
 *
 * render(container, panel) draws one panel: a measured series against its SLA band (stepped, per
 * revision), optional setpoint series on the same axis, and a strip that shows which controller acted at
 * each step. Every drawn sample carries data-t / data-v so tests and tools can read the chart back.
 */
const NS = "http://www.w3.org/2000/svg";
const W = 960, H = 300, M = { l: 52, r: 14, t: 28, b: 48 }, STRIP = 10;
const SETPOINT_COLORS = ["#1f5fa8", "#8a4fb0", "#b07a1f"];
const COLORS = { value: "#17324d", setpoint: "#1f5fa8", band: "rgba(31,122,61,0.16)", bandEdge: "#1f7a3d",
                 policy: "#5aa469", fallback: "#c0392b" };

function el(name, attrs, parent) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function niceTicks(lo, hi, n) {
  const span = hi - lo || 1, raw = span / n, mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 2.5, 5, 10].map((s) => s * mag).find((s) => span / s <= n) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9; v += step) out.push(Math.round(v * 1e6) / 1e6);
  return out;
}

function timeTicks(t0, t1) {
  const span = t1 - t0, hours = [1, 2, 3, 6, 12, 24, 48].find((h) => span / (h * 3600) <= 8) || 96;
  const step = hours * 3600, out = [];
  for (let t = Math.ceil(t0 / step) * step; t <= t1; t += step) out.push(t);
  return out;
}

export function fmtTime(t) {
  const d = new Date(t * 1000), p = (x) => String(x).padStart(2, "0");
  return `${p(d.getUTCMonth() + 1)}-${p(d.getUTCDate())} ${p(d.getUTCHours())}:${p(d.getUTCMinutes())}`;
}

/* Contiguous runs of indices where pick(i) is not null. */
function runs(n, pick) {
  const out = []; let cur = null;
  for (let i = 0; i < n; i++) {
    if (pick(i) == null) { cur = null; continue; }
    if (!cur) { cur = []; out.push(cur); }
    cur.push(i);
  }
  return out;
}

/* panel = {title, unit, t: [s], value: [..], band: [{lo, hi}|null], setpoints: [{name, values}],
 *          modes: ["policy"|"fallback"], stepS, from, to} */
export function render(container, panel) {
  container.textContent = "";
  const n = panel.t.length;
  const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": panel.title,
                          "data-panel": panel.key || "", "data-steps": n }, container);
  if (!n) {
    el("text", { x: W / 2, y: H / 2, "text-anchor": "middle", class: "empty" }, svg).textContent =
      "no recorded steps in this window";
    return svg;
  }
  const t0 = panel.from != null ? Math.min(panel.from, panel.t[0]) : panel.t[0];
  const t1 = panel.to != null ? Math.max(panel.to, panel.t[n - 1]) : panel.t[n - 1];
  // y range: the band, the setpoints and the bulk of the readings (5th-95th percentile widened by their
  // spread); a reading far outside (a faulty sensor) is drawn at the edge as an off-scale marker instead
  // of squashing the chart
  const ys = [], vals = panel.value.filter((v) => v != null).sort((a, b) => a - b);
  const q = (p) => vals[Math.min(vals.length - 1, Math.max(0, Math.round(p * (vals.length - 1))))];
  if (vals.length) {
    const q05 = q(0.05), q95 = q(0.95), spread = Math.max(2, q95 - q05);
    vals.forEach((v) => v >= q05 - spread && v <= q95 + spread && ys.push(v));
  }
  panel.band.forEach((b) => b && ys.push(b.lo, b.hi));
  (panel.setpoints || []).forEach((s) => s.values.forEach((v) => v != null && ys.push(v)));
  if (!ys.length) ys.push(0, 1);
  let lo = Math.min(...ys), hi = Math.max(...ys);
  const pad = Math.max(0.5, (hi - lo) * 0.08); lo -= pad; hi += pad;
  // legend first: its rows (it wraps) set the plot's top margin
  const outsideAt = (i) => panel.value[i] != null && panel.band[i] &&
    (panel.value[i] < panel.band[i].lo - 1e-9 || panel.value[i] > panel.band[i].hi + 1e-9);
  const anyOff = panel.value.some((v) => v != null && (v < lo || v > hi));
  const anyOutside = panel.value.some((v, i) => v != null && !(v < lo || v > hi) && outsideAt(i));
  const items = [["line", COLORS.value, panel.title], ["band", COLORS.band, "SLA band"]]
    .concat((panel.setpoints || []).map((s, k) => ["dash", SETPOINT_COLORS[k % SETPOINT_COLORS.length], s.label || s.name]))
    .concat(anyOutside ? [["dot", COLORS.fallback, "outside the band"]] : [])
    .concat(anyOff ? [["tri", COLORS.fallback, "off scale (drawn at the edge)"]] : [])
    .concat([["box", COLORS.policy, "policy acted"], ["box", COLORS.fallback, "fallback acted"]]);
  const placed = [];
  let lx = M.l, row = 0;
  for (const [kind, color, label] of items) {
    const w = 32 + label.length * 6.2;
    if (lx > M.l && lx + w > W - M.r) { lx = M.l; row++; }
    placed.push({ kind, color, label, x: lx, y: 14 + 16 * row });
    lx += w;
  }
  const mt = M.t + 16 * row;
  const pw = W - M.l - M.r, ph = H - mt - M.b;
  const x = (t) => M.l + ((t - t0) / (t1 - t0 || 1)) * pw;
  const y = (v) => mt + (1 - (Math.min(hi, Math.max(lo, v)) - lo) / (hi - lo)) * ph;
  const offScale = (v) => v < lo || v > hi;
  const dt = panel.stepS || (n > 1 ? (panel.t[n - 1] - panel.t[0]) / (n - 1) : 900);

  const grid = el("g", { class: "grid" }, svg), axis = el("g", { class: "axis" }, svg);
  for (const v of niceTicks(lo, hi, 6)) {
    el("line", { x1: M.l, x2: W - M.r, y1: y(v), y2: y(v) }, grid);
    el("text", { x: M.l - 6, y: y(v) + 4, "text-anchor": "end" }, axis).textContent = v;
  }
  for (const t of timeTicks(t0, t1)) {
    el("line", { x1: x(t), x2: x(t), y1: mt, y2: mt + ph }, grid);
    el("text", { x: x(t), y: H - M.b + STRIP + 18, "text-anchor": "middle" }, axis).textContent = fmtTime(t);
  }
  el("text", { x: 12, y: mt + ph / 2, transform: `rotate(-90 12 ${mt + ph / 2})`, "text-anchor": "middle" },
     axis).textContent = panel.unit;
  el("rect", { x: M.l, y: mt, width: pw, height: ph, fill: "none", stroke: "#c9d0d6" }, svg);

  // SLA band: stepped polygons over the steps where it is known
  const bandG = el("g", { class: "series-band" }, svg);
  for (const r of runs(n, (i) => panel.band[i])) {
    const up = [], down = [];
    for (const i of r) {
      const b = panel.band[i], xa = x(panel.t[i]), xb = x(Math.min(panel.t[i] + dt, t1));
      up.push(`${xa},${y(b.hi)}`, `${xb},${y(b.hi)}`);
      down.unshift(`${xb},${y(b.lo)}`, `${xa},${y(b.lo)}`);
    }
    el("polygon", { points: up.concat(down).join(" "), fill: COLORS.band, stroke: COLORS.bandEdge,
                    "stroke-width": 0.6, "stroke-dasharray": "3 2" }, bandG);
  }

  // setpoints (dashed) and the measured value (solid, one circle per sample)
  (panel.setpoints || []).forEach((s, k) => {
    const g = el("g", { class: "series-setpoint", "data-name": s.name }, svg);
    s.color = SETPOINT_COLORS[k % SETPOINT_COLORS.length];
    for (const r of runs(n, (i) => s.values[i])) {
      el("polyline", { points: r.map((i) => `${x(panel.t[i])},${y(s.values[i])}`).join(" "), fill: "none",
                       stroke: s.color, "stroke-width": 1.2, "stroke-dasharray": "5 3" }, g);
    }
    r2pts(g, s.values, "sp", s.color);
  });
  const vg = el("g", { class: "series-value", "data-name": panel.key || "value" }, svg);
  for (const r of runs(n, (i) => panel.value[i])) {
    el("polyline", { points: r.map((i) => `${x(panel.t[i])},${y(panel.value[i])}`).join(" "), fill: "none",
                     stroke: COLORS.value, "stroke-width": 1.6 }, vg);
  }
  r2pts(vg, panel.value, "pt");

  function r2pts(g, values, cls, color) {
    if (n > 4000) return;
    values.forEach((v, i) => {
      if (v == null) return;
      const outside = cls === "pt" && panel.band[i] && (v < panel.band[i].lo - 1e-9 || v > panel.band[i].hi + 1e-9);
      if (offScale(v)) {
        const up = v > hi, cx = x(panel.t[i]), cy = y(v);
        const tri = el("path", { class: cls + " offscale", d: up ? `M${cx - 4},${cy + 7} L${cx + 4},${cy + 7} L${cx},${cy + 1} Z`
          : `M${cx - 4},${cy - 7} L${cx + 4},${cy - 7} L${cx},${cy - 1} Z`, fill: COLORS.fallback, "data-t": panel.t[i], "data-v": v }, g);
        el("title", {}, tri).textContent = `off scale: ${v} at ${fmtTime(panel.t[i])}`;
        return;
      }
      el("circle", { class: cls + (outside ? " outside" : ""), cx: x(panel.t[i]), cy: y(v),
                     r: cls === "pt" ? (outside ? 2.6 : 1.6) : 0.9,
                     fill: outside ? COLORS.fallback : (cls === "pt" ? COLORS.value : color),
                     "data-t": panel.t[i], "data-v": v }, g);
    });
  }

  // which controller acted: merged runs of the same mode
  const strip = el("g", { class: "series-controller" }, svg), sy = mt + ph + 4;
  let i = 0;
  while (i < n) {
    let j = i;
    while (j + 1 < n && panel.modes[j + 1] === panel.modes[i]) j++;
    const xa = x(panel.t[i]), xb = x(Math.min(panel.t[j] + dt, t1));
    const rect = el("rect", { x: xa, y: sy, width: Math.max(1, xb - xa), height: STRIP,
                              fill: COLORS[panel.modes[i]] || "#999", "data-mode": panel.modes[i],
                              "data-steps": j - i + 1, "data-from": panel.t[i], "data-to": panel.t[j] }, strip);
    el("title", {}, rect).textContent = `${panel.modes[i]}: ${j - i + 1} step(s) from ${fmtTime(panel.t[i])}`;
    i = j + 1;
  }

  // legend
  const lg = el("g", { class: "legend" }, svg);
  for (const { kind, color, label, x: lx0, y: ly } of placed) {
    const item = el("g", { class: "legend-item", "data-kind": kind }, lg);
    if (kind === "line" || kind === "dash") {
      el("line", { x1: lx0, x2: lx0 + 18, y1: ly, y2: ly, stroke: color, "stroke-width": 2,
                   "stroke-dasharray": kind === "dash" ? "5 3" : "" }, item);
    } else if (kind === "dot") {
      el("circle", { class: "marker", cx: lx0 + 9, cy: ly, r: 2.6, fill: color }, item);
    } else if (kind === "tri") {
      el("path", { class: "marker", d: `M${lx0 + 5},${ly - 6} L${lx0 + 13},${ly - 6} L${lx0 + 9},${ly} Z`, fill: color }, item);
    } else {
      el("rect", { x: lx0, y: ly - 5, width: 18, height: 10, fill: color, stroke: kind === "band" ? COLORS.bandEdge : "none" }, item);
    }
    el("text", { x: lx0 + 23, y: ly + 4 }, item).textContent = label;
  }
  return svg;
}
