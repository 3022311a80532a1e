// Pictures of robots: the best robots' thumbnails, the strip of each generation's best
// robot, and the robot panel's gait video. The server draws each once and caches it;
// where it cannot draw (no OpenGL there), its reason takes the picture's place, so a
// robot that cannot be drawn never breaks the page.

import { $, api, el, metres } from "./util.js";

const robotUrl = (run, id) => `runs/${run}/robots/${id}`;
const PAGE = 1000;
const gait = { token: 0, timer: 0 };

/** The API's reason for a picture that did not load (its 503's detail), in its place. */
async function explain(img, url) {
  let text = "no picture";
  try {
    const response = await api(url, { raw: true });
    const body = await response.json().catch(() => null);
    if (typeof body?.detail === "string") text = body.detail;
  } catch (error) {
    text = error.message;
  }
  img.replaceWith(el("span", { class: "media-message", "data-testid": "media-message",
    title: text }, text));
}

/** A robot's body at its start, small; a click goes through to whatever holds it. */
export function thumbnail(run, id, attrs = {}) {
  const url = `${robotUrl(run, id)}/image.png`;
  const img = el("img", { src: url, alt: `robot ${id}`, loading: "lazy", width: 80, height: 60,
    class: "thumb", ...attrs });
  img.addEventListener("error", () => explain(img, url), { once: true });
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

/** The gait video of robot `id`: asked for until the server has drawn it (202), then
 * played; the server's reason in its place when it cannot be drawn. */
export function showGait(run, id) {
  const token = ++gait.token;
  clearTimeout(gait.timer);
  const video = $("robot-video");
  const status = $("robot-video-status");
  video.hidden = true;
  delete video.dataset.ready;
  video.removeAttribute("src");
  status.textContent = "asking for the gait video…";
  const url = `${robotUrl(run, id)}/video.mp4`;
  const poll = async () => {
    let response;
    try {
      response = await api(url, { raw: true });
    } catch (error) {
      if (token === gait.token) status.textContent = error.message;
      return;
    }
    if (token !== gait.token || response.status === 200) response.body?.cancel();
    if (token !== gait.token) return;
    if (response.status === 200) {
      video.src = url; // the browser fetches it again, from its cache, with byte ranges
      video.hidden = false;
      video.dataset.ready = "true";
      status.textContent = "The trial it was scored by, start and end marked (green, red).";
      video.play().catch(() => {}); // muted: allowed to start by itself
      return;
    }
    const body = await response.json().catch(() => null);
    const detail = typeof body?.detail === "string" ? body.detail : `HTTP ${response.status}`;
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
  $("robot-video").pause();
}
