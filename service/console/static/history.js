/* The "Last days" panel: the zone's recorded steps (GET /v1/zones/{id}/history, paged) drawn against the
 * SLA band of the revision active at each step, the setpoints in C and which controller acted. */

import { api } from "./api.js";
import { $, h, num } from "./dom.js";
import { fmtTime, render } from "./chart.js";

async function specPsi(state, ids) {
  const out = {};
  for (const r of state.revisions) out[r.spec_id] = r.psi;
  for (const id of ids) {
    if (id == null || out[id]) continue;
    try { out[id] = (await api("GET", "/v1/specs/" + id)).psi; } catch (_) { out[id] = null; }
  }
  return out;
}

export async function loadChart(state, showError) {
  const days = Number($("#days").value), z = state.zone;
  const last = z.sla && z.sla.last_step_at ? Date.parse(z.sla.last_step_at) / 1000 : Date.now() / 1000;
  const from = last - days * 86400, to = last;
  const steps = [];
  let after = null;
  try {
    for (let page = 0; page < 40; page++) {
      // the window is half-open [from, to): one second past the last step keeps it in
      const q = new URLSearchParams({ from: String(from), to: String(to + 1), limit: "5000" });
      if (after != null) q.set("after", after);
      const res = await api("GET", `/v1/zones/${encodeURIComponent(state.zoneId)}/history?${q}`);
      steps.push(...res.steps);
      if (res.next_after == null) break;
      after = res.next_after;
    }
  } catch (err) { showError(err); return; }
  steps.sort((a, b) => a.t - b.t);
  const psiOf = await specPsi(state, [...new Set(steps.map((s) => s.spec_id))]);
  const sla = state.family.sla || {}, t = steps.map((s) => s.t), modes = steps.map((s) => s.mode);
  const band = (sp, width) => steps.map((s) => {
    const psi = psiOf[s.spec_id];
    return psi && psi[sp] != null && width != null ? { lo: psi[sp] - width, hi: psi[sp] + width } : null;
  });
  const celsiusActions = state.family.actions.filter((a) => a.unit === "C");
  const panels = [{
    key: "temperature", title: "zone air temperature", unit: "C", t, modes, from, to,
    value: steps.map((s) => s.observation.zone_air_temperature ?? null),
    band: band("temperature_setpoint", sla.temperature_band),
    setpoints: celsiusActions.map((a) => ({ name: a.name, label: a.name.replace(/_/g, " "),
                                            values: steps.map((s) => s.setpoints[a.name] ?? null) })),
  }];
  if (sla.humidity_band != null && steps.some((s) => s.observation.zone_relative_humidity != null)) {
    panels.push({ key: "humidity", title: "zone relative humidity", unit: "%RH", t, modes, from, to, setpoints: [],
                  value: steps.map((s) => s.observation.zone_relative_humidity ?? null),
                  band: band("humidity_setpoint", sla.humidity_band) });
  }
  const box = $("#chart");
  box.textContent = "";
  for (const p of panels) render(box.appendChild(h("div", { class: "panel" })), p);
  const nf = modes.filter((m) => m === "fallback").length;
  const dts = t.slice(1).map((x, i) => x - t[i]).filter((d) => d > 0).sort((a, b) => a - b);
  const dt = dts.length ? dts[Math.floor(dts.length / 2)] : 900;
  const out = steps.filter((s) => (s.temperature_violation || 0) > 0);
  const vmax = out.reduce((m, s) => Math.max(m, s.temperature_violation), 0);
  const ch = out.reduce((a, s) => a + s.temperature_violation * dt / 3600, 0);
  $("#chart-summary").textContent = steps.length
    ? `${steps.length} steps, ${fmtTime(t[0])} to ${fmtTime(t[t.length - 1])} UTC; ` +
      `policy acted on ${steps.length - nf}, fallback on ${nf} (${num(100 * nf / steps.length, 1)} %); ` +
      `temperature outside the band on ${out.length} steps (worst ${num(vmax)} C, ${num(ch, 3)} C·h).`
    : `No recorded steps in the ${days} day(s) up to ${fmtTime(to)} UTC.`;
}
