/* The REST client of the console: the key from sessionStorage as a bearer token, the service's error
 * shape {"error": {code, message, field}} turned into an ApiError. */

export const KEY = "dcopilot.apiKey";

export const storedKey = () => sessionStorage.getItem(KEY);
export const storeKey = (key) => sessionStorage.setItem(KEY, key);
export const forgetKey = () => sessionStorage.removeItem(KEY);

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message); this.status = status; this.code = code; this.field = field;
  }
}

export async function api(method, path, body) {
  const headers = { Authorization: "Bearer " + storedKey() };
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
