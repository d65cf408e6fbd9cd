/* DCoPilot operator console: a client of the REST API like any other (no server-side rendering).
 *
 * The API key is kept in sessionStorage (this tab only) and sent as "Authorization: Bearer <key>". What a
 * key may do is decided by the service: a refused call shows the service's own error message.
 */
(function () {
  "use strict";
  const KEY = "dcopilot.apiKey";
  const POLL_MS = 20000;
  const $ = (sel) => document.querySelector(sel);
  const state = { me: null, zones: [], zoneId: null, zone: null, family: null, families: {}, revisions: [],
                  preview: null, previewDraft: null, rollbackRev: null, poll: null };

  class ApiError extends Error {
    constructor(status, code, message, field) {
      super(message); this.status = status; this.code = code; this.field = field;
    }
  }

  async function api(method, path, body) {
    const headers = { Authorization: "Bearer " + sessionStorage.getItem(KEY) };
    if (body !== undefined) headers["Content-Type"] = "application/json";
    const r = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
    const text = await r.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch (_) { data = null; }
    if (!r.ok) {
      const e = (data && data.error) || {};
      throw new ApiError(r.status, e.code || "http_" + r.status, e.message || text || r.statusText, e.field || null);
    }
    return data;
  }

  /* ---------- small DOM helpers ---------- */
  function h(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v == null || v === false) continue;
      if (k === "class") e.className = v;
      else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v === true ? "" : v);
    }
    for (const c of children.flat()) if (c != null) e.append(c instanceof Node ? c : String(c));
    return e;
  }
  const badge = (text, kind) => h("span", { class: "badge " + kind }, text);
  const num = (v, d = 2) => (v == null ? "—" : (Math.round(v * 10 ** d) / 10 ** d).toString());
  const when = (iso) => (iso ? iso.replace("T", " ").replace(/(\.\d+)?(Z|\+00:00)$/, "") : "—");
  const unitOf = (section, name) => {
    const v = state.family && (state.family[section] || []).find((x) => x.name === name);
    return v ? v.unit : "";
  };
  const short = (name) => name.replace(/_setpoint$/, "");
  const kv = (obj, section) =>
    Object.entries(obj || {}).map(([k, v]) => `${short(k)} ${num(v)}${section ? " " + unitOf(section, k) : ""}`).join(", ");

  function banner(message, kind) {
    const b = $("#banner");
    b.textContent = message; b.className = kind || ""; b.hidden = !message;
    if (kind === "info") setTimeout(() => { if (b.textContent === message) b.hidden = true; }, 8000);
  }
  function showError(err) {
    if (err instanceof ApiError) {
      if (err.status === 401) signOut();
      banner(`${err.status} ${err.code}: ${err.message}`);
    } else banner(String(err));
  }

  /* ---------- sign in ---------- */
  async function signIn(key) {
    sessionStorage.setItem(KEY, key);
    try {
      state.me = await api("GET", "/v1/me");
    } catch (err) {
      sessionStorage.removeItem(KEY);
      showError(err);
      return;
    }
    $("#signin").hidden = true; $("#app").hidden = false; $("#whoami").hidden = false;
    $("#who").textContent = `${state.me.name} (${state.me.role})`;
    const canPost = (state.me.permissions || []).includes("specs");
    $("#readonly-note").hidden = canPost;
    $("#readonly-note").textContent = canPost ? "" :
      `This ${state.me.role} key can read; previewing, posting and rolling back need an operator key (the service refuses them).`;
    banner("");
    await loadZones();
    clearInterval(state.poll);
    state.poll = setInterval(() => loadZones(true).catch(() => {}), POLL_MS);
  }

  function signOut(message) {
    sessionStorage.removeItem(KEY);
    clearInterval(state.poll);
    Object.assign(state, { me: null, zones: [], zoneId: null, zone: null });
    $("#app").hidden = true; $("#whoami").hidden = true; $("#signin").hidden = false; $("#zone").hidden = true;
    if (message) banner(message);
  }

  /* ---------- zones ---------- */
  async function family(name) {
    if (!state.families[name]) state.families[name] = await api("GET", "/v1/families/" + encodeURIComponent(name));
    return state.families[name];
  }

  function slaBadge(sla) {
    if (!sla || sla.state === "unknown") return badge("unknown", "unknown");
    if (sla.state === "ok") return badge("in band", "ok");
    const parts = [];
    if (sla.temperature_violation) parts.push(`${num(sla.temperature_violation)} C`);
    if (sla.humidity_violation) parts.push(`${num(sla.humidity_violation)} %RH`);
    return badge("violating " + parts.join(" "), "bad");
  }
  const modeBadge = (mode) => (mode ? badge(mode, mode === "policy" ? "ok" : "warn") : badge("—", "unknown"));
  function trustBadge(z) {
    const t = z.policy_trust;
    if (!t) return h("span", { class: "muted" }, "—");
    return t.state === "distrusted" ? badge("distrusted", "bad") : badge(t.state, "ok");
  }
  const MU_STATUS = { ok: "ok", uncertain: "warn", outside_envelope: "bad", ratio_model: "unknown" };
  /* The telemetry estimate of mu with its confidence: standard error and status where the zone view has them. */
  function muText(z) {
    if (z.mu_estimate == null) return h("span", { class: "muted" }, "no telemetry yet");
    const err = z.mu_estimate_stderr != null ? ` ± ${num(z.mu_estimate_stderr, 1)}` : "";
    const st = z.mu_estimate_status;
    return h("span", { class: "mu-estimate" }, `${num(z.mu_estimate, 1)}${err} servers `,
      st ? badge(st.replace(/_/g, " "), MU_STATUS[st] || "unknown") : null,
      z.mu_pending_since ? badge("change pending", "warn") : null);
  }

  async function loadZones(quiet) {
    try {
      state.zones = (await api("GET", "/v1/zones")).zones;
    } catch (err) { if (!quiet) showError(err); return; }
    for (const z of state.zones) await family(z.family).catch(() => null);
    const body = $("#zones tbody");
    body.textContent = "";
    for (const z of state.zones) {
      const fam = state.families[z.family];
      const psi = z.active_spec ? Object.entries(z.active_spec.psi).map(([k, v]) => {
        const u = fam ? (fam.psi.find((x) => x.name === k) || {}).unit || "" : "";
        return `${k.replace(/_setpoint$/, "")} ${num(v)} ${u}`;
      }).join(", ") + ` (r${z.active_spec.revision})` : "no spec";
      body.append(h("tr", { "data-zone": z.id, class: z.id === state.zoneId ? "selected" : null,
                            onclick: () => selectZone(z.id) },
        h("td", {}, h("b", {}, z.id), z.title ? h("div", { class: "muted" }, z.title) : null),
        h("td", {}, z.family), h("td", { class: "sla" }, slaBadge(z.sla)), h("td", { class: "mode" }, modeBadge(z.sla && z.sla.mode)),
        h("td", { class: "trust" }, trustBadge(z)), h("td", { class: "psi" }, psi), h("td", { class: "mu" }, muText(z)),
        h("td", {}, when(z.sla && z.sla.last_step_at))));
    }
    $("#zones-empty").hidden = state.zones.length > 0;
    if (state.zoneId && quiet) {
      const z = state.zones.find((x) => x.id === state.zoneId);
      if (z) { state.zone = z; renderFacts(); }
    }
  }

  async function selectZone(id) {
    state.zoneId = id;
    document.querySelectorAll("#zones tbody tr").forEach((tr) => tr.classList.toggle("selected", tr.dataset.zone === id));
    try {
      state.zone = await api("GET", "/v1/zones/" + encodeURIComponent(id));
      state.family = await family(state.zone.family);
    } catch (err) { showError(err); return; }
    $("#zone").hidden = false;
    $("#zone-id").textContent = id;
    $("#zone-title").textContent = state.zone.title || "";
    renderFacts();
    buildSpecForm();
    await loadRevisions();
    await loadChart();
  }

  function renderFacts() {
    const z = state.zone, s = z.active_spec, t = z.policy_trust;
    const facts = [
      ["SLA", slaBadge(z.sla)], ["controller at last step", modeBadge(z.sla && z.sla.mode)],
      ["last step (UTC)", when(z.sla && z.sla.last_step_at)],
      ["active revision", s ? `r${s.revision} by ${s.actor}, ${when(s.created_at)}` : "none"],
      ["active SLA", s ? kv(s.psi, "psi") : "—"], ["active mu", s ? kv(s.mu, "mu") : "—"],
      ["mu estimate", muText(z)], ["estimate at (sample time)", when(z.mu_estimate_at)],
      ["auto mu", z.auto_mu ? "on" : "off"], ["family", `${z.family}: ${state.family ? state.family.title : ""}`],
    ];
    if (s && s.extrapolated) facts.push(["envelope", badge("extrapolated", "warn")]);
    if (t) {
      facts.push(["policy trust", trustBadge(z)]);
      if (t.state === "distrusted") facts.push(["distrusted since", `${when(t.since)} (fallback ${num(100 * (t.fallback_share || 0), 0)} % of a day)`]);
    }
    const box = $("#zone-facts");
    box.textContent = "";
    for (const [k, v] of facts) box.append(h("div", { "data-fact": k }, h("b", {}, k), v));
    $("#trust-box").hidden = !(t && t.state === "distrusted");
  }

  /* ---------- post an SLA with a preview ---------- */
  function buildSpecForm() {
    const fam = state.family, s = state.zone.active_spec;
    for (const [section, box, fill] of [["psi", "#psi-fields", true], ["mu", "#mu-fields", false]]) {
      const fs = $(box);
      fs.querySelectorAll(".field").forEach((e) => e.remove());
      for (const v of fam[section]) {
        const current = s ? s[section][v.name] : null;
        const input = h("input", { type: "number", step: "any", name: v.name, "data-section": section,
          value: fill && current != null ? current : null,
          placeholder: !fill ? (section === "mu" && state.zone.mu_estimate != null && v.name === "server_units"
            ? `estimate ${num(state.zone.mu_estimate, 1)}` : current != null ? `keep ${num(current)}` : "required") : null,
          oninput: invalidatePreview });
        fs.append(h("div", { class: "field" }, h("label", {}, `${v.name} (${v.unit})`), input,
          h("span", { class: "muted" }, `trained ${v.low}..${v.high}`)));
      }
    }
    $("#reason").value = "";
    invalidatePreview();
  }

  function draft() {
    const body = { allow_extrapolation: $("#allow-extrapolation").checked };
    for (const input of document.querySelectorAll("#spec-form input[data-section]")) {
      if (input.value === "") continue;
      (body[input.dataset.section] = body[input.dataset.section] || {})[input.name] = Number(input.value);
    }
    return body;
  }

  function invalidatePreview() {
    state.preview = null; state.previewDraft = null;
    $("#activate-btn").disabled = true;
    $("#activate-btn").title = "preview first";
    $("#preview").hidden = true;
  }

  async function doPreview() {
    const body = draft();
    let p;
    try { p = await api("POST", `/v1/zones/${encodeURIComponent(state.zoneId)}/specs/preview`, body); }
    catch (err) { showError(err); return; }
    state.preview = p; state.previewDraft = JSON.stringify(body);
    const box = $("#preview");
    box.textContent = "";
    box.className = p.accepted ? "accepted" : "refused";
    box.append(h("h3", {}, p.accepted
      ? (p.inside_envelope ? "Inside the trained envelope: a post would be accepted"
                           : "Outside the trained envelope: accepted as extrapolated (the revision is flagged)")
      : "A post would be refused"));
    if (p.refusal) box.append(h("p", { class: "refusal" }, p.refusal));
    box.append(h("p", { class: "muted" }, `compared with revision ${p.active_revision == null ? "— (none)" : "r" + p.active_revision}; mu from ${p.mu_source.replace("_", " ")}`));
    if (p.changes.length) {
      box.append(h("table", { class: "changes" },
        h("thead", {}, h("tr", {}, h("th", {}, "value"), h("th", {}, "active"), h("th", {}, "proposed"), h("th", {}, "change"))),
        h("tbody", {}, p.changes.map((c) => h("tr", { "data-change": c.name },
          h("td", {}, `${c.name} (${c.unit})`), h("td", {}, num(c.active)), h("td", {}, num(c.proposed)),
          h("td", {}, c.active == null ? "new" : (c.proposed - c.active > 0 ? "+" : "") + num(c.proposed - c.active)))))));
    } else box.append(h("p", {}, "No change against the active revision."));
    const out = p.policy_output;
    if (out) {
      const unitA = (name) => (state.family.actions.find((a) => a.name === name) || {}).unit || "";
      box.append(h("p", { class: "muted" }, `Setpoints at the last recorded step (${window.DCChart.fmtTime(out.t)} UTC), ` +
                  "before rate limits and the safety layer:"));
      box.append(h("table", { class: "policy-output" },
        h("thead", {}, h("tr", {}, h("th", {}, "setpoint"), h("th", {}, "active policy"), h("th", {}, "proposed"), h("th", {}, "change"))),
        h("tbody", {}, Object.entries(out.proposed).map(([name, v]) => {
          const a = out.active ? out.active[name] : null;
          return h("tr", { "data-action": name }, h("td", {}, `${name} (${unitA(name)})`), h("td", {}, num(a)), h("td", {}, num(v)),
                   h("td", {}, a == null ? "new" : (v - a > 0 ? "+" : "") + num(v - a)));
        }))));
    }
    box.hidden = false;
    $("#activate-btn").disabled = !p.accepted;
    $("#activate-btn").title = p.accepted ? "post this spec and make it active" : "the preview was refused";
  }

  async function doActivate() {
    const body = draft();
    if (JSON.stringify(body) !== state.previewDraft) { invalidatePreview(); banner("The form changed: preview again."); return; }
    body.reason = $("#reason").value;
    let rev;
    try { rev = await api("POST", `/v1/zones/${encodeURIComponent(state.zoneId)}/specs`, body); }
    catch (err) { showError(err); return; }
    banner(`Revision r${rev.revision} is active (policy ${rev.policy_id}, generated in ${num(rev.generation_us / 1000, 2)} ms).`, "info");
    await afterChange();
  }

  async function afterChange() {
    await loadZones(true);
    await selectZone(state.zoneId);
  }

  /* ---------- revision history and rollback ---------- */
  async function loadRevisions() {
    try {
      state.revisions = (await api("GET", `/v1/zones/${encodeURIComponent(state.zoneId)}/specs?limit=1000`)).specs;
    } catch (err) { showError(err); return; }
    const body = $("#revisions tbody");
    body.textContent = "";
    for (const r of state.revisions) {
      const flags = [];
      if (r.active) flags.push(badge("active", "ok"));
      if (r.rollback_of != null) flags.push(badge(`rollback of r${r.rollback_of}`, "unknown"));
      if (r.extrapolated) flags.push(badge("extrapolated", "warn"));
      if (r.source === "telemetry") flags.push(badge("telemetry", "unknown"));
      body.append(h("tr", { "data-revision": r.revision, class: r.active ? "active" : null },
        h("td", {}, `r${r.revision}`, h("div", {}, flags)), h("td", {}, when(r.created_at)), h("td", {}, r.actor),
        h("td", { class: "psi" }, kv(r.psi, "psi")), h("td", {}, kv(r.mu, "mu")), h("td", { class: "why" }, r.reason || "—"),
        h("td", {}, r.active ? null : h("button", { type: "button", class: "rollback", onclick: () => askRollback(r) }, `Roll back to r${r.revision}`))));
    }
    $("#rollback-form").hidden = true;
  }

  function askRollback(r) {
    state.rollbackRev = r;
    $("#rollback-what").textContent = `Re-activate r${r.revision} (${kv(r.psi, "psi")}) as a new revision:`;
    $("#rollback-reason").value = "";
    $("#rollback-form").hidden = false;
    $("#rollback-reason").focus();
  }

  async function doRollback(ev) {
    ev.preventDefault();
    const r = state.rollbackRev;
    let rev;
    try {
      rev = await api("POST", `/v1/zones/${encodeURIComponent(state.zoneId)}/specs/${r.revision}/rollback`,
                      { reason: $("#rollback-reason").value });
    } catch (err) { showError(err); return; }
    banner(`Rolled back: r${rev.revision} re-activates r${rev.rollback_of}.`, "info");
    await afterChange();
  }

  async function doTrust(ev) {
    ev.preventDefault();
    try {
      await api("POST", `/v1/zones/${encodeURIComponent(state.zoneId)}/policy-trust`, { reason: $("#trust-reason").value });
    } catch (err) { showError(err); return; }
    banner("The zone's policy is trusted again.", "info");
    await afterChange();
  }

  /* ---------- chart of the last days ---------- */
  async function specPsi(ids) {
    const out = {};
    for (const r of state.revisions) out[r.spec_id] = r.psi;
    for (const id of ids) {
      if (id == null || out[id]) continue;
      try { out[id] = (await api("GET", "/v1/specs/" + id)).psi; } catch (_) { out[id] = null; }
    }
    return out;
  }

  async function loadChart() {
    const days = Number($("#days").value), z = state.zone;
    const last = z.sla && z.sla.last_step_at ? Date.parse(z.sla.last_step_at) / 1000 : Date.now() / 1000;
    const from = last - days * 86400, to = last;
    const steps = [];
    let after = null;
    try {
      for (let page = 0; page < 40; page++) {
        const q = new URLSearchParams({ from: String(from), to: String(to), limit: "5000" });
        if (after != null) q.set("after", after);
        const res = await api("GET", `/v1/zones/${encodeURIComponent(state.zoneId)}/history?${q}`);
        steps.push(...res.steps);
        if (res.next_after == null) break;
        after = res.next_after;
      }
    } catch (err) { showError(err); return; }
    steps.sort((a, b) => a.t - b.t);
    const psiOf = await specPsi([...new Set(steps.map((s) => s.spec_id))]);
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
    for (const p of panels) window.DCChart.render(box.appendChild(h("div", { class: "panel" })), p);
    const nf = modes.filter((m) => m === "fallback").length;
    const dts = t.slice(1).map((x, i) => x - t[i]).filter((d) => d > 0).sort((a, b) => a - b);
    const dt = dts.length ? dts[Math.floor(dts.length / 2)] : 900;
    const out = steps.filter((s) => (s.temperature_violation || 0) > 0);
    const vmax = out.reduce((m, s) => Math.max(m, s.temperature_violation), 0);
    const ch = out.reduce((a, s) => a + s.temperature_violation * dt / 3600, 0);
    $("#chart-summary").textContent = steps.length
      ? `${steps.length} steps, ${window.DCChart.fmtTime(t[0])} to ${window.DCChart.fmtTime(t[t.length - 1])} UTC; ` +
        `policy acted on ${steps.length - nf}, fallback on ${nf} (${num(100 * nf / steps.length, 1)} %); ` +
        `temperature outside the band on ${out.length} steps (worst ${num(vmax)} C, ${num(ch, 3)} C·h).`
      : `No recorded steps in the ${days} day(s) up to ${window.DCChart.fmtTime(to)} UTC.`;
  }

  /* ---------- wiring ---------- */
  $("#signin-form").addEventListener("submit", (ev) => { ev.preventDefault(); signIn($("#key").value.trim()); $("#key").value = ""; });
  $("#signout").addEventListener("click", () => signOut());
  $("#refresh").addEventListener("click", async () => { await loadZones(); if (state.zoneId) await selectZone(state.zoneId); });
  $("#preview-btn").addEventListener("click", doPreview);
  $("#activate-btn").addEventListener("click", doActivate);
  $("#allow-extrapolation").addEventListener("change", invalidatePreview);
  $("#rollback-form").addEventListener("submit", doRollback);
  $("#rollback-cancel").addEventListener("click", () => { $("#rollback-form").hidden = true; });
  $("#trust-form").addEventListener("submit", doTrust);
  $("#days").addEventListener("change", () => loadChart());
  if (sessionStorage.getItem(KEY)) signIn(sessionStorage.getItem(KEY));
})();
