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
  const send = (token) => fetch(path, { ...init, headers: withToken(headers, token) });
  const sent = storedToken();
  let response = await send(sent);
  if (response.status === 401) {
    // The server needs its API token: ask once (every request waiting on the same
    // question), keep it for this tab, and send it from then on.
    const token = await askToken(sent);
    if (token) {
      response = await send(token);
      if (response.status === 401) forgetToken(token);
    }
  }
  if (raw) return response;
  const body = await response.json().catch(() => null);
  if (!response.ok) throw new ApiError(response.status, body);
  return body;
}

const TOKEN_KEY = "robofarm.apiToken";
let asking = null;

function storedToken() {
  try {
    return sessionStorage.getItem(TOKEN_KEY);
  } catch {
    return null;
  }
}

function withToken(headers, token) {
  return token ? { ...headers, authorization: `Bearer ${token}` } : headers;
}

function forgetToken(token) {
  if (storedToken() === token) sessionStorage.removeItem(TOKEN_KEY);
}

/** The token to send after a 401 to `sent`: one already stored since, else the user's
 * answer to one prompt shared by every request that is waiting (null: cancelled). */
function askToken(sent) {
  const stored = storedToken();
  if (stored && stored !== sent) return Promise.resolve(stored);
  if (asking === null) {
    asking = new Promise((resolve) => {
      const answer = window.prompt("This robofarm server needs its API token:");
      const token = answer ? answer.trim() : "";
      if (token) sessionStorage.setItem(TOKEN_KEY, token);
      resolve(token || null);
    }).finally(() => {
      asking = null;
    });
  }
  return asking;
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
