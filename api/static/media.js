// Pictures: the charts the server draws (matplotlib's SVG), and of robots: the best robots'
// thumbnails, the strip of each generation's best robot, and the robot panel's gait video. The server draws each once and caches it;
// where it cannot draw (no OpenGL there), its reason takes the picture's place, so a
// robot that cannot be drawn never breaks the page. Each is fetched through api(), with
// the token when the server needs one (an <img> or <video> cannot send it: with
// --auth-reads it would get a 401), and shown from an object URL, revoked once it is
// no longer needed.

import { $, api, el, metres } from "./util.js";

const robotUrl = (run, id) => `runs/${run}/robots/${id}`;
const PAGE = 1000;
const gait = { token: 0, timer: 0, src: null };

/** The detail of a response that is not the file (a 503's reason, a 202's progress). */
async function detailOf(response) {
  const body = await response.json().catch(() => null);
  return typeof body?.detail === "string" ? body.detail : `HTTP ${response.status}`;
}

/** The picture's place taken by `text`, the reason it is not shown. */
function explain(img, text) {
  img.replaceWith(el("span", { class: "media-message", "data-testid": "media-message",
    title: text }, text));
}

/** Fetch the still at `url` into `img`; the object URL is revoked once the picture is
 * decoded (it stays on show), or the server's reason put in its place. */
async function loadStill(img, url) {
  let response;
  try {
    response = await api(url, { raw: true });
    if (response.status !== 200) {
      explain(img, await detailOf(response));
      return;
    }
    const src = URL.createObjectURL(await response.blob());
    img.addEventListener("load", () => URL.revokeObjectURL(src), { once: true });
    img.addEventListener("error", () => {
      URL.revokeObjectURL(src);
      explain(img, "no picture");
    }, { once: true });
    img.src = src;
  } catch (error) {
    explain(img, error.message);
  }
}

const chartRequests = new WeakMap(); // <img> -> the number of its latest request

/**
 * Show the server's chart at `url` (SVG drawn by matplotlib, never by this page) in the
 * <img> `img`, fetched through api() with the token like every picture. It is shown as a
 * data: URL, which needs no revoking and which a test can read back; the chart on show
 * stays until the new one has arrived, so a refresh does not flicker, and an answer to an
 * older request that arrives last is dropped. Where the server answers with an error, its
 * reason becomes the picture's text.
 */
export async function showChart(img, url) {
  const request = (chartRequests.get(img) ?? 0) + 1;
  chartRequests.set(img, request);
  const response = await api(url, { raw: true });
  const text = response.status === 200 ? await response.text() : await detailOf(response);
  if (chartRequests.get(img) !== request) return;
  if (response.status !== 200) {
    img.removeAttribute("src");
    img.alt = text;
    img.dataset.state = "error";
    return;
  }
  img.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(text)}`;
  img.dataset.state = "drawn";
  img.dataset.chart = url;
}

const nearby = typeof IntersectionObserver === "function"
  ? new IntersectionObserver((entries) => {
    for (const entry of entries) {
      if (!entry.isIntersecting) continue;
      nearby.unobserve(entry.target);
      entry.target.dispatchEvent(new Event("robofarm:visible"));
    }
  }, { rootMargin: "1250px" }) // about where Chrome starts a loading="lazy" picture
  : null;

/** Call `load` once `img` comes near the screen (as loading="lazy" would). */
function whenVisible(img, load) {
  if (nearby === null) {
    load();
    return;
  }
  img.addEventListener("robofarm:visible", load, { once: true });
  nearby.observe(img);
}

/** A robot's body at its start, small; a click goes through to whatever holds it. */
export function thumbnail(run, id, attrs = {}) {
  const url = `${robotUrl(run, id)}/image.png`;
  const img = el("img", { alt: `robot ${id}`, width: 80, height: 60, class: "thumb",
    ...attrs });
  whenVisible(img, () => loadStill(img, url));
  return img;
}

/** The best robot born in each generation, oldest first, each opening its panel. */
export async function drawStrip(run, open) {
  const robots = [];
  for (let offset = 0; ; offset += PAGE) {
    const page = await api(`runs/${run}/robots?limit=${PAGE}&offset=${offset}`);
    robots.push(...page);
    if (page.length < PAGE) break;
  }
  const best = new Map();
  for (const r of robots) {
    if (r.status !== "done") continue;
    const known = best.get(r.generation);
    if (!known || r.fitness > known.fitness) best.set(r.generation, r);
  }
  const items = [...best.values()].sort((a, b) => a.generation - b.generation).map((r) => {
    const item = el("figure", { class: "strip-item", "data-testid": "strip-item",
      "data-generation": r.generation, "data-robot-id": r.robot_id, tabindex: 0,
      title: `open robot ${r.robot_id}` },
    thumbnail(run, r.robot_id), el("figcaption", {}, `gen ${r.generation}: ${metres(r.fitness)} m`));
    item.addEventListener("click", () => open(r.robot_id));
    item.addEventListener("keydown", (e) => { if (e.key === "Enter") open(r.robot_id); });
    return item;
  });
  $("strip").replaceChildren(...items);
  $("strip-empty").hidden = items.length > 0;
}

/** The video element empty, and the object URL it showed revoked. */
function dropVideo(video) {
  video.pause();
  video.removeAttribute("src");
  video.load(); // let go of the old file
  if (gait.src !== null) URL.revokeObjectURL(gait.src);
  gait.src = null;
}

/** The gait video of robot `id`: asked for until the server has drawn it (202), then
 * played from an object URL; the server's reason in its place when it cannot be drawn. */
export function showGait(run, id) {
  const token = ++gait.token;
  clearTimeout(gait.timer);
  const video = $("robot-video");
  const status = $("robot-video-status");
  video.hidden = true;
  delete video.dataset.ready;
  dropVideo(video);
  status.textContent = "asking for the gait video…";
  const url = `${robotUrl(run, id)}/video.mp4`;
  const poll = async () => {
    let response;
    let blob = null;
    try {
      response = await api(url, { raw: true });
      if (token !== gait.token) {
        response.body?.cancel();
        return;
      }
      if (response.status === 200) blob = await response.blob();
    } catch (error) {
      if (token === gait.token) status.textContent = error.message;
      return;
    }
    if (token !== gait.token) return;
    if (blob !== null) {
      dropVideo(video);
      gait.src = URL.createObjectURL(blob);
      video.src = gait.src;
      video.hidden = false;
      video.dataset.ready = "true";
      status.textContent = "The trial it was scored by, start and end marked (green, red).";
      video.play().catch(() => {}); // muted: allowed to start by itself
      return;
    }
    const detail = await detailOf(response);
    if (token !== gait.token) return;
    if (response.status === 202) {
      status.textContent = `${detail}…`;
      const wait = Number(response.headers.get("retry-after")) || 2;
      gait.timer = setTimeout(poll, wait * 1000);
      return;
    }
    status.textContent = `No video: ${detail}`;
    status.dataset.failed = "true";
  };
  delete status.dataset.failed;
  poll();
}

export function stopGait() {
  gait.token += 1;
  clearTimeout(gait.timer);
  dropVideo($("robot-video"));
}
