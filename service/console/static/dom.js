/* Small DOM and formatting helpers of the console (no framework). */

export const $ = (sel) => document.querySelector(sel);

export function h(tag, attrs, ...children) {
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
export const badge = (text, kind) => h("span", { class: "badge " + kind }, text);
export const num = (v, d = 2) => (v == null ? "—" : (Math.round(v * 10 ** d) / 10 ** d).toString());
/* A number as a person reads it: `digits` significant digits, at most `maxDecimals` decimals, never an
   exponent (7.08e-13 -> "0", 721.1719999986599 -> "721.2"); the same rule as the CLI's tables.number. */
export function sig(v, digits = 4, maxDecimals = 4) {
  if (v == null) return "—";
  if (!Number.isFinite(v)) return String(v);
  if (v === 0) return "0";
  const decimals = Math.min(maxDecimals, Math.max(0, digits - 1 - Math.floor(Math.log10(Math.abs(v)))));
  let text = v.toFixed(decimals);
  if (text.includes(".")) text = text.replace(/0+$/, "").replace(/\.$/, "");
  return text === "-0" ? "0" : text;
}
/* "estimate ± error unit" with sig (the error with 2 significant digits). */
export const plusMinus = (v, err, unit) =>
  `${v == null ? "—" : sig(v) + (err != null ? " ± " + sig(err, 2) : "")}${unit ? " " + unit : ""}`;
/* An age in seconds as "40 s", "12 min", "5.2 h", "152 d" (the CLI's tables.duration). */
export function duration(s) {
  if (s == null) return "—";
  for (const [limit, unit, scale] of [[120, "s", 1], [7200, "min", 60], [172800, "h", 3600]]) {
    if (s < limit) return `${sig(s / scale, 2)} ${unit}`;
  }
  return `${sig(s / 86400, 3)} d`;
}
/* Fahrenheit <-> Celsius for the console's °F entry (the service converts what is posted). */
export const fToC = (f) => ((f - 32) * 5) / 9;
export const cToF = (c) => (c * 9) / 5 + 32;
export const when = (iso) => (iso ? iso.replace("T", " ").replace(/(\.\d+)?(Z|\+00:00)$/, "") : "—");

/* The message line. It is sticky at the top of the viewport (console.css), so an error shows where the
   user is looking however far down the page they are; errors stay until dismissed or replaced. */
let bannerSeq = 0;
export function banner(message, kind) {
  const b = $("#banner"), seq = ++bannerSeq;
  b.textContent = "";
  b.className = kind || ""; b.hidden = !message;
  if (!message) return;
  b.append(h("span", { class: "message" }, message),
           h("button", { type: "button", class: "dismiss", title: "dismiss", "aria-label": "dismiss",
                         onclick: () => { b.hidden = true; } }, "×"));
  if (kind === "info") setTimeout(() => { if (seq === bannerSeq) b.hidden = true; }, 8000);
}
