/* °F entry for the temperature values of the SLA form: a °C/°F choice beside each value in C. What the
 * operator typed is posted with `units: {name: "F"}` and the service converts it (the preview's table
 * shows the converted °C value and what was entered); the form shows the °C equivalent as one types. */

import { cToF, fToC, h, sig } from "./dom.js";

const C = (v) => sig(v, 4, 2);

/** The unit choice and the live "= x °C" note for `input`, or null when the value is not in C. */
export function unitPicker(input, unit, onchange) {
  if (unit !== "C") return null;
  const sel = h("select", { class: "unit", "data-unit-for": input.name, "aria-label": `unit of ${input.name}` },
    h("option", { value: "C" }, "°C"), h("option", { value: "F" }, "°F"));
  const both = h("span", { class: "both muted", "data-both": input.name });
  const show = () => {
    const v = Number(input.value);
    both.textContent = sel.value === "F" && input.value !== "" && Number.isFinite(v) ? `= ${C(fToC(v))} °C` : "";
  };
  sel.addEventListener("change", () => {  // keep the temperature, change its unit
    if (input.value !== "" && Number.isFinite(Number(input.value))) {
      const v = Number(input.value);
      input.value = C(sel.value === "F" ? cToF(v) : fToC(v));
    }
    show();
    onchange();
  });
  input.addEventListener("input", show);
  return [sel, both];
}

/** The trained range in C, and in °F for a value in C. */
export const trainedRange = (v) =>
  `trained ${v.low}..${v.high}` + (v.unit === "C" ? ` (${C(cToF(v.low))}..${C(cToF(v.high))} °F)` : "");

/** `{name: "F"}` for every value of the form entered in °F (the request's `units`). */
export function draftUnits(form) {
  const out = {};
  for (const sel of form.querySelectorAll("select.unit")) {
    const input = form.querySelector(`input[name="${sel.dataset.unitFor}"]`);
    if (sel.value === "F" && input && input.value !== "") out[sel.dataset.unitFor] = "F";
  }
  return out;
}

/** " (77 °F entered)" for a value the draft gave in °F, else "". */
export function entered(draft, name) {
  if (!draft.units || draft.units[name] !== "F") return "";
  const v = (draft.psi || {})[name] ?? (draft.mu || {})[name];
  return ` (${C(v)} °F entered)`;
}
