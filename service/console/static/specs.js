/* Posting an SLA through its preview, the revision history and rollback. Each call is the service's to
 * allow: a refusal (403 for a viewer, 422 for a bad value) is shown as the service worded it. */

import { api } from "./api.js";
import { $, badge, banner, h, num, when } from "./dom.js";
import { fmtTime } from "./chart.js";
import { draftUnits, entered, trainedRange, unitPicker } from "./units.js";

let app = null; // {state, showError, afterChange, kv}

/** Wire the forms once; ``ctx`` gives the console's state and callbacks. */
export function initSpecs(ctx) {
  app = ctx;
  $("#preview-btn").addEventListener("click", doPreview);
  $("#activate-btn").addEventListener("click", doActivate);
  $("#allow-extrapolation").addEventListener("change", invalidatePreview);
  $("#rollback-form").addEventListener("submit", doRollback);
  $("#rollback-cancel").addEventListener("click", () => { $("#rollback-form").hidden = true; });
  for (const sel of ["#reason", "#rollback-reason"]) {
    $(sel).addEventListener("input", () => { if ($(sel).value.trim()) $(`${sel}-error`).hidden = true; });
  }
}

export function buildSpecForm() {
  const fam = app.state.family, s = app.state.zone.active_spec;
  for (const [section, box, fill] of [["psi", "#psi-fields", true], ["mu", "#mu-fields", false]]) {
    const fs = $(box);
    fs.querySelectorAll(".field").forEach((e) => e.remove());
    for (const v of fam[section]) {
      const current = s ? s[section][v.name] : null;
      const input = h("input", { type: "number", step: "any", name: v.name, "data-section": section,
        value: fill && current != null ? current : null,
        placeholder: !fill ? (section === "mu" && app.state.zone.mu_estimate != null && v.name === "server_units"
          ? `estimate ${num(app.state.zone.mu_estimate, 1)}` : current != null ? `keep ${num(current)}` : "required") : null,
        oninput: invalidatePreview });
      fs.append(h("div", { class: "field" }, h("label", {}, `${v.name} (${v.unit})`),
        h("span", { class: "entry" }, input, unitPicker(input, v.unit, invalidatePreview)),
        h("span", { class: "muted" }, trainedRange(v))));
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
  const units = draftUnits($("#spec-form"));
  if (Object.keys(units).length) body.units = units;
  return body;
}

function invalidatePreview() {
  app.state.preview = null; app.state.previewDraft = null;
  $("#activate-btn").disabled = true;
  $("#activate-btn").title = "preview first";
  $("#preview").hidden = true;
}

async function doPreview() {
  const body = draft();
  let p;
  try { p = await api("POST", `/v1/zones/${encodeURIComponent(app.state.zoneId)}/specs/preview`, body); }
  catch (err) { app.showError(err); return; }
  app.state.preview = p; app.state.previewDraft = JSON.stringify(body);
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
        h("td", {}, `${c.name} (${c.unit})`), h("td", {}, num(c.active)), h("td", {}, num(c.proposed) + entered(body, c.name)),
        h("td", {}, c.active == null ? "new" : (c.proposed - c.active > 0 ? "+" : "") + num(c.proposed - c.active)))))));
  } else box.append(h("p", {}, "No change against the active revision."));
  const out = p.policy_output;
  if (out) {
    const unitA = (name) => (app.state.family.actions.find((a) => a.name === name) || {}).unit || "";
    box.append(h("p", { class: "muted" }, `Setpoints at the last recorded step (${fmtTime(out.t)} UTC), ` +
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
  box.querySelector("h3").scrollIntoView({ block: "nearest" });  // the verdict where the operator looks
  $("#activate-btn").disabled = !p.accepted;
  $("#activate-btn").title = p.accepted ? "post this spec and make it active" : "the preview was refused";
}

async function doActivate() {
  const body = draft();
  if (JSON.stringify(body) !== app.state.previewDraft) { invalidatePreview(); banner("The form changed: preview again."); return; }
  body.reason = requireReason("#reason");
  if (body.reason == null) return;
  let rev;
  try { rev = await api("POST", `/v1/zones/${encodeURIComponent(app.state.zoneId)}/specs`, body); }
  catch (err) { app.showError(err); return; }
  banner(`Revision r${rev.revision} is active (policy ${rev.policy_id}, generated in ${num(rev.generation_us / 1000, 2)} ms).`, "info");
  await app.afterChange();
}

/* ---------- revision history and rollback ---------- */
export async function loadRevisions() {
  try {
    app.state.revisions = (await api("GET", `/v1/zones/${encodeURIComponent(app.state.zoneId)}/specs?limit=1000`)).specs;
  } catch (err) { app.showError(err); return; }
  const body = $("#revisions tbody");
  body.textContent = "";
  for (const r of app.state.revisions) {
    const flags = [];
    if (r.active) flags.push(badge("active", "ok"));
    if (r.rollback_of != null) flags.push(badge(`rollback of r${r.rollback_of}`, "unknown"));
    if (r.extrapolated) flags.push(badge("extrapolated", "warn"));
    if (r.source === "telemetry") flags.push(badge("telemetry", "unknown"));
    body.append(h("tr", { "data-revision": r.revision, class: r.active ? "active" : null },
      h("td", { "data-label": "rev" }, `r${r.revision}`, h("div", {}, flags)),
      h("td", { class: "when", "data-label": "when (UTC)" }, when(r.created_at)), h("td", { "data-label": "who" }, r.actor),
      h("td", { class: "psi", "data-label": "SLA" }, app.kv(r.psi, "psi")), h("td", { "data-label": "mu" }, app.kv(r.mu, "mu")),
      h("td", { class: "why", "data-label": "why" }, r.reason || "—"),
      h("td", { class: "act", "data-label": "" }, r.active ? null : h("button", { type: "button", class: "rollback", onclick: () => askRollback(r) }, `Roll back to r${r.revision}`))));
  }
  $("#rollback-form").hidden = true;
}

/** The reason typed in ``sel``, or null after saying, next to the field, that it is required. */
function requireReason(sel) {
  const input = $(sel), err = $(`${sel}-error`), value = input.value.trim();
  err.hidden = value !== "";
  input.setAttribute("aria-invalid", value === "" ? "true" : "false");
  if (value !== "") return value;
  err.textContent = "A reason is required: it is kept with who and when.";
  input.focus();
  return null;
}

/** Ask the service what a rollback to ``r`` would activate, and show it before the operator confirms. */
async function askRollback(r) {
  app.state.rollbackRev = r;
  $("#rollback-what").textContent = `Re-activate r${r.revision} (${app.kv(r.psi, "psi")}) as a new revision:`;
  $("#rollback-reason").value = "";
  $("#rollback-reason-error").hidden = true;
  const box = $("#rollback-preview");
  box.textContent = "";
  $("#rollback-form").hidden = false;
  $("#rollback-confirm").disabled = true;
  let p;
  try { p = await api("POST", `/v1/zones/${encodeURIComponent(app.state.zoneId)}/specs/${r.revision}/rollback/preview`, {}); }
  catch (err) { app.showError(err); $("#rollback-confirm").disabled = false; return; } // the service decides
  if (p.refusal) box.append(h("p", { class: "refusal" }, p.refusal));
  if (p.changes.length) {
    box.append(h("table", { class: "changes" },
      h("thead", {}, h("tr", {}, h("th", {}, "value"), h("th", {}, `active r${p.active_revision}`), h("th", {}, "rollback"))),
      h("tbody", {}, p.changes.map((c) => h("tr", { "data-change": c.name },
        h("td", {}, `${c.name} (${c.unit})`), h("td", {}, num(c.active)), h("td", {}, num(c.proposed)))))));
  } else box.append(h("p", {}, "No change against the active revision."));
  const est = p.mu_estimate;
  if (est) {
    box.append(h("p", { class: "mu-vs-estimate" }, `${est.name}: the rollback restores ${num(est.rollback)}; ` +
      `the current estimate is ${num(est.estimate)}${est.stderr != null ? " ± " + num(est.stderr) : ""} ` +
      `(${est.difference > 0 ? "+" : ""}${num(est.difference)}).`));
  }
  $("#rollback-confirm").disabled = !p.accepted;
  $("#rollback-reason").focus();
  $("#rollback-form").scrollIntoView({ block: "nearest" });  // the whole form, Confirm included (layout)
}

async function doRollback(ev) {
  ev.preventDefault();
  const r = app.state.rollbackRev;
  const reason = requireReason("#rollback-reason");
  if (reason == null) return;
  let rev;
  try {
    rev = await api("POST", `/v1/zones/${encodeURIComponent(app.state.zoneId)}/specs/${r.revision}/rollback`,
                    { reason });
  } catch (err) { app.showError(err); return; }
  banner(`Rolled back: r${rev.revision} re-activates r${rev.rollback_of}.`, "info");
  await app.afterChange();
}
