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
export const when = (iso) => (iso ? iso.replace("T", " ").replace(/(\.\d+)?(Z|\+00:00)$/, "") : "—");

export function banner(message, kind) {
  const b = $("#banner");
  b.textContent = message; b.className = kind || ""; b.hidden = !message;
  if (kind === "info") setTimeout(() => { if (b.textContent === message) b.hidden = true; }, 8000);
}
