// What every part of the dashboard shares: the one way it calls the API (relative URLs,
// so the page works behind a path prefix too), safe element builders, number formats.

export const $ = (id) => document.getElementById(id);

export class ApiError extends Error {
  constructor(status, body) {
    super(typeof body?.detail === "string" ? body.detail : `HTTP ${status}`);
    this.status = status;
    this.body = body;
  }
}

/** The parsed JSON body, or an ApiError; with `raw: true` the response itself, whatever
 * its status (media: a 202 to wait on, a 503 saying why, a file not to parse). */
export async function api(path, options = {}) {
  const { raw, ...init } = options;
  const headers = { accept: raw ? "*/*" : "application/json" };
  if (init.body !== undefined) headers["content-type"] = "application/json";
  const response = await fetch(path, { ...init, headers });
  if (raw) return response;
  const body = await response.json().catch(() => null);
  if (!response.ok) throw new ApiError(response.status, body);
  return body;
}

/** An element whose children are nodes or plain text: data never becomes markup. */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value !== null && value !== undefined) node.setAttribute(key, String(value));
  }
  node.append(...children);
  return node;
}

/** A link that saves `value` as a pretty-printed JSON file, built in the page. */
export function jsonDownload(value, file, attrs, label) {
  const text = `${JSON.stringify(value, null, 2)}\n`;
  return el("a", { href: `data:application/json;charset=utf-8,${encodeURIComponent(text)}`,
    download: file, ...attrs }, label);
}

export const int = (n) => Number(n).toLocaleString("en-US");
export const metres = (v) => (v === null || v === undefined ? "–" : v.toFixed(3));
export const short = (v) => {
  const a = Math.abs(v);
  if (a >= 1e6) return `${+(v / 1e6).toPrecision(3)}M`;
  if (a >= 1e4) return `${+(v / 1e3).toPrecision(3)}k`;
  return String(+v.toPrecision(4));
};
