/* DCoPilot operator console: a client of the REST API like any other (no server-side rendering).
 *
 * The API key is kept in sessionStorage (this tab only) and sent as "Authorization: Bearer <key>". What a
 * key may do is decided by the service: a refused call shows the service's own error message.
 * This module: sign-in, the zone list and the zone's facts; specs.js posts and rolls back, history.js
 * draws the last days, chart.js is the SVG chart.
 */

import { ApiError, api, forgetKey, storeKey, storedKey } from "./api.js";
import { $, badge, banner, duration, h, num, plusMinus, when } from "./dom.js";
import { loadChart } from "./history.js";
import { buildSpecForm, initSpecs, loadRevisions } from "./specs.js";

const POLL_MS = 20000;
const state = { me: null, zones: [], zoneId: null, zone: null, family: null, families: {}, revisions: [],
                preview: null, previewDraft: null, rollbackRev: null, poll: null };

const unitOf = (section, name) => {
  const v = state.family && (state.family[section] || []).find((x) => x.name === name);
  return v ? v.unit : "";
};
const short = (name) => name.replace(/_setpoint$/, "");
const kv = (obj, section) =>
  Object.entries(obj || {}).map(([k, v]) => `${short(k)} ${num(v)}${section ? " " + unitOf(section, k) : ""}`).join(", ");

function showError(err) {
  if (err instanceof ApiError) {
    if (err.status === 401) signOut();
    banner(`${err.status} ${err.code}: ${err.message}`);
  } else banner(String(err));
}

async function signIn(key) {
  storeKey(key);
  try {
    state.me = await api("GET", "/v1/me");
  } catch (err) {
    forgetKey();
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
  forgetKey();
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
  if (sla.state === "stale") {  // the BMS is silent: its last "in band" is not known to hold
    const b = badge(`stale: no step for ${duration(sla.last_step_age_s)}`, "bad");
    b.title = `the last control step reached the service ${duration(sla.last_step_age_s)} ago ` +
              `(stale after ${duration(sla.stale_after_s)}); check the BMS gateway`;
    return b;
  }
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
  if (t.state === "distrusted") return badge("distrusted", "bad");
  return t.state === "probation" ? badge("on probation", "warn") : badge(t.state, "ok");
}
const MU_STATUS = { ok: "ok", uncertain: "warn", outside_envelope: "bad", ratio_model: "unknown" };
/* The telemetry estimate of mu with its confidence: standard error and status where the zone view has them. */
function muText(z) {
  if (z.mu_estimate == null) return h("span", { class: "muted" }, "no telemetry yet");
  const st = z.mu_estimate_status;
  return h("span", { class: "mu-estimate" }, `${plusMinus(z.mu_estimate, z.mu_estimate_stderr, "servers")} `,
    st ? badge(st.replace(/_/g, " "), MU_STATUS[st] || "unknown") : null,
    z.mu_pending_since ? badge("change pending", "warn") : null);
}

const MU_VECTOR_STATUS = { ok: "ok", uncertain: "warn", not_identifiable: "unknown", outside_envelope: "bad" };
/* The whole identified mu (reported, not used): estimate ± standard error and status per parameter, the
   reason as the row's tooltip. */
function muVectorText(z) {
  const v = z.mu_vector;
  if (!v) return h("span", { class: "muted" }, "no telemetry yet");
  return h("span", { class: "mu-vector" }, ...v.parameters.map((p) =>
    h("div", { "data-mu": p.name, title: p.reason || null },
      `${p.name}: ${plusMinus(p.estimate, p.stderr, p.unit)} `,
      badge(p.status.replace(/_/g, " "), MU_VECTOR_STATUS[p.status] || "unknown"))));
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
    // data-label: the column name, shown beside each cell where the table reflows into cards (console.css)
    body.append(h("tr", { "data-zone": z.id, class: z.id === state.zoneId ? "selected" : null,
                          onclick: () => selectZone(z.id) },
      h("td", { "data-label": "zone" }, h("b", {}, z.id), z.title ? h("div", { class: "muted" }, z.title) : null),
      h("td", { "data-label": "family" }, z.family), h("td", { class: "sla", "data-label": "SLA" }, slaBadge(z.sla)),
      h("td", { class: "mode", "data-label": "controller" }, modeBadge(z.sla && z.sla.mode)),
      h("td", { class: "trust", "data-label": "policy trust" }, trustBadge(z)),
      h("td", { class: "psi", "data-label": "active SLA" }, psi), h("td", { class: "mu", "data-label": "mu estimate" }, muText(z)),
      h("td", { class: "last", "data-label": "last step (UTC)" }, when(z.sla && z.sla.last_step_at))));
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
  await loadChart(state, showError);
}

function renderFacts() {
  const z = state.zone, s = z.active_spec, t = z.policy_trust;
  const facts = [
    ["SLA", slaBadge(z.sla)], ["controller at last step", modeBadge(z.sla && z.sla.mode)],
    ["last step (UTC)", when(z.sla && z.sla.last_step_at)],
    ["last step received", z.sla && z.sla.last_step_age_s != null
      ? `${duration(z.sla.last_step_age_s)} ago (stale after ${duration(z.sla.stale_after_s)})` : "—"],
    ["active revision", s ? `r${s.revision} by ${s.actor}, ${when(s.created_at)}` : "none"],
    ["active SLA", s ? kv(s.psi, "psi") : "—"], ["active mu", s ? kv(s.mu, "mu") : "—"],
    ["mu estimate", muText(z)], ["estimate at (sample time)", when(z.mu_estimate_at)],
    ["identified plant (mu vector)", muVectorText(z)],
    ["auto mu", z.auto_mu ? "on" : "off"], ["family", `${z.family}: ${state.family ? state.family.title : ""}`],
  ];
  const site = state.family && state.family.site;
  if (site) facts.push(["site artefact", `${site.site}: base family ${state.family.base_family}, trained on ${site.scene_file} (sha256 ${site.scene_sha256.slice(0, 12)})`]);
  if (s && s.extrapolated) facts.push(["envelope", badge("extrapolated", "warn")]);
  if (t) {
    facts.push(["policy trust", trustBadge(z)]);
    const failed = t.probation_count ? `; ${t.probation_count} failed probation${t.probation_count > 1 ? "s" : ""}` : "";
    if (t.state === "distrusted") {
      facts.push(["distrusted since", `${when(t.since)} (out of band on ${num(100 * (t.fallback_share || 0), 0)} % of the policy's steps)`]);
      facts.push(["retries on probation at", `${when(t.probation_at)}${failed}`]);
    }
    if (t.state === "probation") facts.push(["on probation since", `${when(t.since)}${failed}`]);
  }
  const box = $("#zone-facts");
  box.textContent = "";
  for (const [k, v] of facts) box.append(h("div", { "data-fact": k }, h("b", {}, k), v));
  $("#trust-box").hidden = !(t && (t.state === "distrusted" || t.state === "probation"));
}

async function doTrust(ev) {
  ev.preventDefault();
  try {
    await api("POST", `/v1/zones/${encodeURIComponent(state.zoneId)}/policy-trust`, { reason: $("#trust-reason").value });
  } catch (err) { showError(err); return; }
  banner("The zone's policy is trusted again.", "info");
  await afterChange();
}

async function afterChange() {
  await loadZones(true);
  await selectZone(state.zoneId);
}

$("#signin-form").addEventListener("submit", (ev) => { ev.preventDefault(); signIn($("#key").value.trim()); $("#key").value = ""; });
$("#signout").addEventListener("click", () => signOut());
$("#refresh").addEventListener("click", async () => { await loadZones(); if (state.zoneId) await selectZone(state.zoneId); });
initSpecs({ state, showError, afterChange, kv });
$("#trust-form").addEventListener("submit", doTrust);
$("#days").addEventListener("change", () => loadChart(state, showError));
if (storedKey()) signIn(storedKey());
