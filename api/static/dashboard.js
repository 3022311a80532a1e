// robofarm dashboard. It reads only the JSON API of the server that served it (relative
// URLs, so it works behind a path prefix too) and draws its charts as inline SVG, so that
// it needs no build step and nothing from the internet.

const $ = (id) => document.getElementById(id);
const ENDED = new Set(["finished", "failed", "cancelled"]);
const ACTIVE = new Set(["queued", "running"]);
const BEST_LIMIT = 5;
// The charts' <svg> elements are in the HTML, so the SVG namespace is read off one of them
// instead of being spelled out as a URL in this file.
const SVG_NS = $("chart-diversity").namespaceURI;
const state = { selected: null, progress: new Map(), detailKey: null, refreshes: 0, timer: 0 };

/** Seconds between refreshes: ?refresh=SECONDS, 0 for none; 5 if absent or unreadable. */
function refreshSeconds() {
  const raw = new URLSearchParams(location.search).get("refresh");
  const value = raw === null || raw.trim() === "" ? NaN : Number(raw);
  if (!Number.isFinite(value) || value < 0) return 5;
  return value === 0 ? 0 : Math.max(value, 0.5);
}

class ApiError extends Error {
  constructor(status, body) {
    super(typeof body?.detail === "string" ? body.detail : `HTTP ${status}`);
    this.status = status;
    this.body = body;
  }
}

async function api(path, options = {}) {
  const headers = { accept: "application/json" };
  if (options.body !== undefined) headers["content-type"] = "application/json";
  const response = await fetch(path, { ...options, headers });
  const body = await response.json().catch(() => null);
  if (!response.ok) throw new ApiError(response.status, body);
  return body;
}

/** An element whose children are nodes or plain text: data never becomes markup. */
function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value !== null && value !== undefined) node.setAttribute(key, String(value));
  }
  node.append(...children);
  return node;
}

function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, String(value));
  node.append(...children);
  return node;
}

const int = (n) => Number(n).toLocaleString("en-US");
const metres = (v) => (v === null || v === undefined ? "–" : v.toFixed(3));
const short = (v) => {
  const a = Math.abs(v);
  if (a >= 1e6) return `${+(v / 1e6).toPrecision(3)}M`;
  if (a >= 1e4) return `${+(v / 1e3).toPrecision(3)}k`;
  return String(+v.toPrecision(4));
};

// ---- charts ---------------------------------------------------------------------------

const W = 440, H = 250, M = { left: 52, right: 12, top: 30, bottom: 40 };

/** Round tick values covering [lo, hi], about `count` of them (1, 2 or 5 times 10^k). */
function ticks(lo, hi, count, integer) {
  const raw = (hi - lo) / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  let step = [1, 2, 5, 10].map((f) => f * mag).find((s) => (hi - lo) / s <= count);
  if (integer) step = Math.max(1, Math.round(step));
  const out = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) {
    out.push(+v.toPrecision(12));
  }
  return out;
}

/** [lo, hi] of `values`, widened by `pad` of the span; one value gets ±10 % (or ±1). */
function domain(values, pad) {
  const lo = Math.min(...values), hi = Math.max(...values);
  if (hi - lo < 1e-12) {
    const wide = Math.abs(hi) * 0.1 || 1;
    return [lo - wide, hi + wide];
  }
  return [lo - (hi - lo) * pad, hi + (hi - lo) * pad];
}

/** A line chart: `series` are {key, label, points: [[x, y]]}, `band` [[x, lo, hi]]. */
function lineChart(node, { xLabel, yLabel, series, band = [], integerX = false, unit = "" }) {
  node.setAttribute("viewBox", `0 0 ${W} ${H}`);
  node.replaceChildren();
  const all = series.flatMap((s) => s.points);
  if (all.length === 0) {
    node.append(svg("text", { x: W / 2, y: H / 2, "text-anchor": "middle" },
      "no completed generation yet"));
    return;
  }
  const xs = all.map((p) => p[0]);
  const x0 = Math.min(...xs), x1 = Math.max(x0 + 1, ...xs); // one generation: [g, g + 1]
  const [y0, y1] = domain([...all.map((p) => p[1]), ...band.flatMap((b) => [b[1], b[2]])], 0.05);
  const sx = (x) => M.left + ((x - x0) / (x1 - x0)) * (W - M.left - M.right);
  const sy = (y) => H - M.bottom - ((y - y0) / (y1 - y0)) * (H - M.top - M.bottom);
  const xt = ticks(x0, x1, 6, integerX).filter((t) => t >= x0 && t <= x1);
  const yt = ticks(y0, y1, 5, false).filter((t) => t >= y0 && t <= y1);
  for (const t of yt) {
    node.append(
      svg("line", { class: "grid", x1: M.left, x2: W - M.right, y1: sy(t), y2: sy(t) }),
      svg("text", { x: M.left - 6, y: sy(t) + 4, "text-anchor": "end", "data-tick": "y" },
        short(t)));
  }
  for (const t of xt) {
    node.append(svg("text", { x: sx(t), y: H - M.bottom + 15, "text-anchor": "middle",
      "data-tick": "x" }, short(t)));
  }
  node.append(
    svg("line", { class: "axis", x1: M.left, x2: W - M.right, y1: H - M.bottom, y2: H - M.bottom }),
    svg("line", { class: "axis", x1: M.left, x2: M.left, y1: M.top, y2: H - M.bottom }),
    svg("text", { class: "label", x: (M.left + W - M.right) / 2, y: H - 6,
      "text-anchor": "middle", "data-testid": "x-label" }, xLabel),
    svg("text", { class: "label", x: 12, y: (M.top + H - M.bottom) / 2, "text-anchor": "middle",
      transform: `rotate(-90 12 ${(M.top + H - M.bottom) / 2})`, "data-testid": "y-label" },
      yLabel));
  if (band.length > 0) {
    const upper = band.map((b) => `${sx(b[0])},${sy(b[2])}`);
    const lower = band.map((b) => `${sx(b[0])},${sy(b[1])}`).reverse();
    node.append(svg("polygon", { class: "band", points: [...upper, ...lower].join(" ") }));
  }
  for (const s of [...series].reverse()) { // the first series is drawn last, on top
    const line = svg("polyline", { class: `line ${s.key}`, "data-series": s.key,
      points: s.points.map(([x, y]) => `${sx(x)},${sy(y)}`).join(" ") });
    const dot = ([x, y]) => svg("circle", { class: s.key, cx: sx(x), cy: sy(y), r: 2.5 },
      svg("title", {}, `${s.label} at ${xLabel} ${int(x)}: ${+y.toPrecision(5)}${unit}`));
    const dots = s.dots === false ? [] : s.points.map(dot); // a dot's title is its tooltip
    node.append(line, ...dots);
  }
  const legend = svg("g", { class: "legend", "data-testid": "legend" });
  let lx = M.left + 4;
  for (const s of series) {
    legend.append(
      svg("line", { class: `line ${s.key}`, x1: lx, x2: lx + 18, y1: 12, y2: 12 }),
      svg("text", { x: lx + 22, y: 16 }, s.label));
    lx += 30 + s.label.length * 6.5;
  }
  if (band.length > 0) {
    legend.append(svg("rect", { class: "band", x: lx, y: 7, width: 18, height: 10 }),
      svg("text", { x: lx + 22, y: 16 }, "mean ± std"));
  }
  node.append(legend);
}

function drawCharts(gens) {
  const fitness = (x) => ({
    series: [
      { key: "best", label: "best", points: gens.map((g) => [x(g), g.best]) },
      { key: "mean", label: "mean", points: gens.map((g) => [x(g), g.mean]) },
      { key: "best_so_far", label: "best so far", dots: false,
        points: gens.map((g) => [x(g), g.best_so_far]) },
    ],
    band: gens.map((g) => [x(g), g.mean - g.std, g.mean + g.std]),
    yLabel: "fitness (m forward)",
    unit: " m",
  });
  lineChart($("chart-fitness-generations"),
    { ...fitness((g) => g.generation), xLabel: "generation", integerX: true });
  lineChart($("chart-fitness-evaluations"),
    { ...fitness((g) => g.evaluations), xLabel: "function evaluations", integerX: true });
  const diverse = gens.filter((g) => g.diversity !== null);
  lineChart($("chart-diversity"), {
    series: [{ key: "diversity", label: "mean tree edit distance",
      points: diverse.map((g) => [g.generation, g.diversity]) }],
    xLabel: "generation", yLabel: "mean TED", integerX: true,
  });
}

// ---- runs table and the selected run --------------------------------------------------

function runRow(run) {
  const p = state.progress.get(run.id);
  const fraction = p ? p.fraction_done : 0;
  const fill = el("div");
  fill.style.width = `${(fraction * 100).toFixed(1)}%`;
  const row = el("tr", { "data-testid": "run-row", "data-run-id": run.id, "data-status": run.status,
    "aria-selected": run.id === state.selected, tabindex: 0 },
    el("td", { class: "num" }, String(run.id)),
    el("td", { class: "name", title: run.name ?? "" }, run.name ?? ""),
    el("td", { "data-col": "status" },
      el("span", { class: `status status-${run.status}` }, run.status)),
    el("td", { class: "num", "data-col": "generation" },
      `${run.generation < 0 ? "–" : run.generation} / ${p ? p.last_generation : "?"}`),
    el("td", { class: "num", "data-col": "evaluations" },
      p ? `${int(p.live_evaluations)} / ${int(p.max_evaluations)}` : int(run.evaluations)),
    el("td", { class: "num", "data-col": "best" }, metres(p?.best_so_far)),
    el("td", { "data-col": "progress", "data-fraction": fraction },
      el("span", { class: "bar" }, fill),
      el("span", { class: "pct" }, `${Math.floor(fraction * 100)}%`)));
  row.addEventListener("click", () => select(run.id));
  row.addEventListener("keydown", (e) => { if (e.key === "Enter") select(run.id); });
  return row;
}

function renderRuns(runs) {
  $("runs-body").replaceChildren(...runs.map(runRow));
  $("runs-empty").hidden = runs.length > 0;
}

function facts(p) {
  const c = p.config;
  const budget = c.generations !== null ? `${c.generations} generations`
    : `${int(c.max_evaluations)} evaluations`;
  const current = ACTIVE.has(p.status)
    ? `${p.robots_done} / ${p.robots_total}${p.robots_failed ? ` (${p.robots_failed} failed)` : ""}`
    : null;
  return [
    ["status", p.status], ["seed", p.seed], ["budget", budget],
    ["population", `${c.population_size} + ${c.offspring_size}`],
    ["selection", c.survivor_selection], ["learning", `${c.learning_budget} samples`],
    ["physics", `${c.physics}, ${c.duration} s`],
    ["diversity",
      p.diversity === null ? "–" : `${p.diversity.toFixed(2)} (gen ${p.diversity_generation})`],
    [`gen ${p.current_generation} robots`, current], ["coordinator", p.coordinator],
    ["created", new Date(p.created_at).toLocaleString()], ["error", p.error],
  ].filter(([, v]) => v !== null && v !== undefined);
}

function renderBest(runId, robots) {
  const none = el("tr", {}, el("td", { colspan: 6, class: "muted" }, "no robot evaluated yet"));
  $("best-body").replaceChildren(...(robots.length === 0 ? [none] : []), ...robots.map((r, i) => {
    const save = (genome, file, testid, label) => el("a", {
      href: `data:application/json;charset=utf-8,${encodeURIComponent(`${JSON.stringify(genome, null, 2)}\n`)}`,
      download: file, "data-testid": testid, "data-robot-id": r.robot_id }, label);
    const link = el("span", {}, save(r.genome, `run-${runId}-robot-${r.robot_id}.json`,
      "download-genome", "as born"), ...(r.learned_genome ? [" · ", save(r.learned_genome,
      `run-${runId}-robot-${r.robot_id}-learned.json`, "download-learned", "learned")] : []));
    return el("tr", { "data-testid": "best-row" }, el("td", {}, String(i + 1)),
      el("td", { class: "num" }, String(r.robot_id)),
      el("td", { class: "num" }, `gen ${r.generation}`),
      el("td", { class: "num" }, metres(r.fitness)),
      el("td", { class: "num" }, int(r.evaluations ?? 0)),
      el("td", {}, link));
  }));
}

async function renderDetail() {
  const id = state.selected;
  const p = id === null ? undefined : state.progress.get(id);
  $("detail").hidden = p === undefined;
  $("detail-empty").hidden = p !== undefined;
  if (p === undefined) return;
  $("detail-title").textContent = `Run ${p.id}${p.name ? `: ${p.name}` : ""}`;
  $("cancel-run").hidden = !ACTIVE.has(p.status);
  $("detail-facts").replaceChildren(...facts(p).map(([k, v]) =>
    el("div", {}, el("dt", {}, k), el("dd", { "data-fact": k }, String(v)))));
  const key = [id, p.status, p.generation, p.live_evaluations, p.diversity_generation].join(":");
  if (key === state.detailKey) return; // nothing new: keep what is drawn
  const [gens, best] = await Promise.all(
    [api(`runs/${id}/generations`), api(`runs/${id}/best?limit=${BEST_LIMIT}`)]);
  if (state.selected !== id) return; // another run was selected meanwhile
  state.detailKey = key;
  drawCharts(gens);
  renderBest(id, best);
  $("detail").dataset.generations = gens.length;
}

function select(id) {
  state.selected = id;
  state.detailKey = null;
  $("detail-message").textContent = "";
  history.replaceState(null, "", `${location.search}#run=${id}`);
  for (const row of $("runs-body").rows) {
    row.setAttribute("aria-selected", String(Number(row.dataset.runId) === id));
  }
  renderDetail().catch(showError);
}

// ---- refreshing -----------------------------------------------------------------------

async function refresh() {
  try {
    const runs = await api("runs");
    await Promise.all(runs.map(async (run) => {
      const known = state.progress.get(run.id);
      if (known && ENDED.has(run.status) && known.status === run.status) return; // ended: final
      state.progress.set(run.id, await api(`runs/${run.id}`));
    }));
    runs.sort((a, b) => b.id - a.id);
    renderRuns(runs);
    await renderDetail();
    $("banner").hidden = true;
    const every = refreshSeconds();
    $("refresh-status").textContent = `updated ${new Date().toLocaleTimeString()}; ` +
      (every > 0 ? `refreshing every ${every} s` : "auto-refresh off");
  } catch (error) {
    showError(error);
  }
  state.refreshes += 1;
  document.body.dataset.refreshes = state.refreshes;
}

function showError(error) {
  $("banner").textContent = `Could not reach the API: ${error.message}`;
  $("banner").hidden = false;
}

let inflight = null, again = false;
/** Refresh now; a call during a refresh runs one more after it, so nothing is missed. */
function refreshNow() {
  clearTimeout(state.timer);
  if (inflight) { again = true; return inflight; }
  inflight = (async () => { do { again = false; await refresh(); } while (again); })()
    .finally(() => { inflight = null; schedule(); });
  return inflight;
}

function schedule() {
  const every = refreshSeconds();
  if (every === 0) return;
  // A hidden tab skips its turns; showing it again refreshes at once (visibilitychange).
  state.timer = setTimeout(() => (document.hidden ? schedule() : refreshNow()), every * 1000);
}

// ---- actions --------------------------------------------------------------------------

$("cancel-run").addEventListener("click", async () => {
  const id = state.selected;
  if (!confirm(`Cancel run ${id}? What it evaluated so far is kept.`)) return;
  try {
    await api(`runs/${id}/cancel`, { method: "POST" });
  } catch (error) {
    $("detail-message").textContent = error.message;
  }
  state.progress.delete(id);
  await refreshNow();
});

/** The 422's errors as lines naming their field (the API's msg already names most). */
function problems(error) {
  const detail = error.body?.detail;
  if (!Array.isArray(detail)) return [{ field: null, text: error.message }];
  return detail.map((d) => {
    const loc = (d.loc ?? []).filter((part) => part !== "body").map(String);
    const msg = String(d.msg ?? "");
    const named = loc.length === 0 || msg.startsWith(`${loc[loc.length - 1]}:`);
    return { field: loc[0] ?? null, text: named ? msg : `${loc.join(".")}: ${msg}` };
  });
}

function showProblems(list) {
  $("launch-errors").replaceChildren(...list.map((p) => el("li", {}, p.text)));
  for (const p of list) if (p.field) $(`launch-${p.field}`)?.setAttribute("aria-invalid", "true");
}

$("launch-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  $("launch-errors").replaceChildren();
  $("launch-status").textContent = "";
  for (const node of $("launch-form").querySelectorAll("[aria-invalid]")) {
    node.removeAttribute("aria-invalid");
  }
  const text = $("launch-overrides").value.trim();
  let overrides;
  try {
    overrides = text === "" ? {} : JSON.parse(text);
  } catch (error) {
    showProblems([{ field: "overrides", text: `overrides: not valid JSON (${error.message})` }]);
    return;
  }
  // A seed beyond JavaScript's exact integers goes as text: the API parses it exactly.
  const seedText = $("launch-seed").value.trim();
  const seedNumber = Number(seedText);
  const seed = seedText === "" ? null : Number.isSafeInteger(seedNumber) ? seedNumber : seedText;
  const body = { preset: $("launch-preset").value, overrides, seed,
    name: $("launch-name").value.trim() || null };
  $("launch-submit").disabled = true;
  try {
    const run = await api("runs", { method: "POST", body: JSON.stringify(body) });
    $("launch-status").textContent = `Run ${run.id} queued.`;
    select(run.id);
    await refreshNow();
  } catch (error) {
    showProblems(error instanceof ApiError
      ? problems(error) : [{ field: null, text: error.message }]);
  } finally {
    $("launch-submit").disabled = false;
  }
});

$("refresh-now").addEventListener("click", () => refreshNow());
document.addEventListener("visibilitychange", () => { if (!document.hidden) refreshNow(); });

const fromHash = /^#run=(\d+)$/.exec(location.hash);
if (fromHash) state.selected = Number(fromHash[1]);
refreshNow();
