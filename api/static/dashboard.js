// robofarm dashboard. It reads only the API of the server that served it (relative URLs,
// so it works behind a path prefix too), and shows the charts the server draws with
// matplotlib (SVG) instead of drawing any itself, so that it needs no build step and
// nothing from the internet. The page's modules: this one (runs, the selected run,
// refreshing, launching), robot.js (the robot panel), media.js (the server's charts and
// pictures) and util.js (the API call, element builders, formats).

import { drawStrip, showChart, thumbnail } from "./media.js";
import { hideRobot, onRobotChange, showRobot, shownRobot } from "./robot.js";
import { $, api, ApiError, el, int, jsonDownload, metres } from "./util.js";

const ENDED = new Set(["finished", "failed", "cancelled"]);
const ACTIVE = new Set(["queued", "running"]);
const BEST_LIMIT = 5;
const state = { selected: null, progress: new Map(), detailKey: null, refreshes: 0, timer: 0 };

/** Seconds between refreshes: ?refresh=SECONDS, 0 for none; 5 if absent or unreadable. */
function refreshSeconds() {
  const raw = new URLSearchParams(location.search).get("refresh");
  const value = raw === null || raw.trim() === "" ? NaN : Number(raw);
  if (!Number.isFinite(value) || value < 0) return 5;
  return value === 0 ? 0 : Math.max(value, 0.5);
}

// ---- charts ---------------------------------------------------------------------------

const RUN_CHARTS = ["fitness-generations", "fitness-evaluations", "diversity"];

/** The run's charts fetched again: called when its poll sees a new generation. */
function drawCharts(id) {
  for (const name of RUN_CHARTS) {
    showChart($(`chart-${name}`), `runs/${id}/charts/${name}.svg`).catch(showError);
  }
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
    // A study's condition, its levels only (the keys are in the title): "elitist, 30".
    el("td", { class: "condition", "data-col": "condition", title: run.condition ?? "" },
      (run.condition ?? "–").split(", ").map((kv) => kv.split("=").pop()).join(", ")),
    el("td", { class: "num", "data-col": "seed" }, String(run.seed)),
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

const PHYSICS_PACKAGES = ["mujoco", "numpy", "scipy", "scikit-learn", "scikit-optimize"];

/** A stored stack in one line, as `robofarm.worker.stack.describe` writes it: "mujoco 4.0.1,
 * numpy 2.4.6, ..., robofarm 0.1.0 (physics 3f...)"; "unknown" for a run recorded before
 * runs recorded their stacks. */
function describeStack(stack) {
  if (!stack || Object.keys(stack).length === 0) return "unknown";
  const packages = stack.packages ?? {};
  const listed = PHYSICS_PACKAGES.map((name) => `${name} ${packages[name] ?? "?"}`).join(", ");
  return `${listed}, python ${stack.python ?? "?"}, ${stack.platform ?? "?"}, `
    + `robofarm ${stack.robofarm ?? "?"} (physics ${stack.fingerprint ?? "?"})`;
}

function facts(p) {
  const c = p.config;
  const budget = c.generations !== null ? `${c.generations} generations`
    : `${int(c.max_evaluations)} evaluations`;
  const current = ACTIVE.has(p.status)
    ? `${p.robots_done} / ${p.robots_total}${p.robots_failed ? ` (${p.robots_failed} failed)` : ""}`
    : null;
  const paperTed = p.diversity_paper === null ? "–" : p.diversity_paper.toFixed(2);
  return [
    ["status", p.status], ["seed", p.seed], ["budget", budget],
    ["population", `${c.population_size} + ${c.offspring_size}`],
    ["selection", c.survivor_selection], ["learning", `${c.learning_budget} samples`],
    ["physics", `${c.physics}, ${c.duration} s`],
    ["diversity", p.diversity === null ? "–"
      : `zss ${p.diversity.toFixed(2)}, paper ${paperTed} (gen ${p.diversity_generation})`],
    [`gen ${p.current_generation} robots`, current], ["coordinator", p.coordinator],
    ["fingerprint", p.fingerprint ?? "unknown"],
    ["created", new Date(p.created_at).toLocaleString()], ["error", p.error],
  ].filter(([, v]) => v !== null && v !== undefined);
}

/** The best robots; a row opens its robot panel, its links save its genome as born and
 * learned (a click on a link only saves). */
function renderBest(runId, robots) {
  const none = el("tr", {}, el("td", { colspan: 7, class: "muted" }, "no robot evaluated yet"));
  $("best-body").replaceChildren(...(robots.length === 0 ? [none] : []), ...robots.map((r, i) => {
    const base = `run-${runId}-robot-${r.robot_id}`;
    const ids = (testid) => ({ "data-testid": testid, "data-robot-id": r.robot_id });
    const link = el("span", {}, jsonDownload(r.genome, `${base}.json`, ids("download-genome"),
      "as born"), ...(r.learned_genome ? [" · ", jsonDownload(r.learned_genome,
      `${base}-learned.json`, ids("download-learned"), "learned")] : []));
    const row = el("tr", { "data-testid": "best-row", "data-robot-id": r.robot_id, tabindex: 0,
      "aria-selected": shownRobot()?.id === r.robot_id, title: `open robot ${r.robot_id}` },
      el("td", {}, String(i + 1)),
      el("td", { class: "thumb-cell" }, thumbnail(runId, r.robot_id, ids("best-thumb"))),
      el("td", { class: "num" }, String(r.robot_id)),
      el("td", { class: "num" }, `gen ${r.generation}`),
      el("td", { class: "num" }, metres(r.fitness)),
      el("td", { class: "num" }, int(r.evaluations ?? 0)),
      el("td", {}, link));
    row.addEventListener("click", (e) => {
      if (!e.target.closest("a")) showRobot(runId, r.robot_id);
    });
    row.addEventListener("keydown", (e) => { if (e.key === "Enter") showRobot(runId, r.robot_id); });
    return row;
  }));
}

/** The URL's fragment says what is on show (#run=3&robot=7), so a reload shows it again. */
function remember() {
  const robot = shownRobot();
  const fragment = state.selected === null ? ""
    : `#run=${state.selected}${robot ? `&robot=${robot.id}` : ""}`;
  history.replaceState(null, "", `${location.search}${fragment}`);
  for (const row of $("best-body").rows) {
    if (row.dataset.robotId === undefined) continue;
    row.setAttribute("aria-selected", String(Number(row.dataset.robotId) === robot?.id));
  }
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
  // Why the run makes no progress now (no node has its physics), and the software that
  // simulates it: the same physics is what makes its numbers reproducible.
  $("detail-waiting").hidden = !p.waiting;
  $("detail-waiting").textContent = p.waiting ? `Waiting: ${p.waiting}` : "";
  $("detail-stack").textContent = describeStack(p.stack);
  const key = [id, p.status, p.generation, p.live_evaluations, p.diversity_generation].join(":");
  if (key === state.detailKey) return; // nothing new: keep what is drawn
  const [gens, best] = await Promise.all(
    [api(`runs/${id}/generations`), api(`runs/${id}/best?limit=${BEST_LIMIT}`)]);
  if (state.selected !== id) return; // another run was selected meanwhile
  state.detailKey = key;
  drawCharts(id);
  renderBest(id, best);
  drawStrip(id, (robotId) => showRobot(id, robotId)).catch(showError);
  $("detail").dataset.generations = gens.length;
  const robot = shownRobot();
  if (robot?.run === id) await showRobot(id, robot.id); // it may have survived one more
}

function select(id) {
  if (shownRobot()?.run !== id) hideRobot();
  state.selected = id;
  state.detailKey = null;
  $("detail-message").textContent = "";
  remember();
  for (const row of $("runs-body").rows) {
    row.setAttribute("aria-selected", String(Number(row.dataset.runId) === id));
  }
  renderDetail().catch(showError);
}

// ---- studies: each condition's mean and spread, live -----------------------------------

const studyView = { id: null, drawn: null };
const STUDY_CHARTS = ["fitness-generation", "fitness-evaluations", "diversity-generation",
  "diversity-evaluations"];

function drawStudy(curves) {
  // The charts only when the curves changed: each is drawn by the server, not for free.
  const key = JSON.stringify(curves);
  if (key !== studyView.drawn) {
    studyView.drawn = key;
    for (const name of STUDY_CHARTS) {
      showChart($(`study-${name}`), `studies/${curves.id}/charts/${name}.svg?band=${curves.spread}`)
        .catch(showError);
    }
  }
  $("study-conditions").replaceChildren(...curves.conditions.map((c) => el("tr",
    { "data-testid": "study-condition" }, el("td", {}, c.label),
    el("td", {}, ...c.runs.flatMap((id, i) => {
      const link = el("a", { href: `#run=${id}`, "data-testid": "study-run", "data-run-id": id },
        String(id));
      link.addEventListener("click", (e) => { e.preventDefault(); select(id); });
      return i === 0 ? [link] : [" ", link];
    })))));
  $("study-tests").replaceChildren(...curves.tests.map((t) => el("tr",
    { "data-testid": "study-test" }, el("td", { class: "num" }, String(t.at_generation)),
    el("td", {}, `${t.first} vs ${t.second}`), el("td", { class: "num" }, t.p_holm.toFixed(3)),
    el("td", { class: "num" }, t.a12.toFixed(2)),
    el("td", { class: "num" }, t.paired_p === null ? "–" : t.paired_p.toFixed(3)))));
  $("study").dataset.studyId = curves.id;
  $("study").dataset.band = curves.spread;
}

async function refreshStudies() {
  const studies = await api("studies");
  $("studies-empty").hidden = studies.length > 0;
  $("study-list").replaceChildren(...studies.map((s) => {
    const button = el("button", { type: "button", "data-testid": "study-button",
      "data-study-id": s.id, "aria-pressed": s.id === studyView.id },
      `${s.name} (${s.status}, ${Math.floor(s.fraction_done * 100)}%)`);
    button.addEventListener("click", () => { studyView.id = s.id; refreshStudies().catch(showError); });
    return button;
  }));
  $("study").hidden = studyView.id === null;
  if (studyView.id === null) return;
  drawStudy(await api(`studies/${studyView.id}/curves?band=${$("study-band").value}`));
}

$("study-band").addEventListener("change", () => refreshStudies().catch(showError));

// ---- jobs: batches of learning tasks beside the runs (robofarm posthoc) ----------------

function jobRow(job) {
  const fill = el("div");
  fill.style.width = `${(job.fraction_done * 100).toFixed(1)}%`;
  const source = job.source_study_id !== null ? `study ${job.source_study_id}`
    : `runs ${(job.config.runs ?? []).join(", ")}`;
  return el("tr", { "data-testid": "job-row", "data-job-id": job.id, "data-status": job.status },
    el("td", { class: "num" }, String(job.id)),
    el("td", {}, job.kind),
    el("td", { "data-col": "source" }, source),
    el("td", { "data-col": "status" },
      el("span", { class: `status status-${job.status}` }, job.status)),
    el("td", { class: "num", "data-col": "robots" }, `${job.tasks_done + job.tasks_failed} / ${job.tasks}`),
    el("td", { class: "num", "data-col": "evaluations" }, `${job.evaluations} / ${job.max_evaluations}`),
    el("td", { "data-col": "progress", "data-fraction": job.fraction_done },
      el("span", { class: "bar" }, fill),
      el("span", { class: "pct" }, `${Math.floor(job.fraction_done * 100)}%`)));
}

async function refreshJobs() {
  const jobs = await api("jobs");
  jobs.sort((a, b) => b.id - a.id);
  $("jobs-empty").hidden = jobs.length > 0;
  $("jobs-table").hidden = jobs.length === 0;
  $("jobs-body").replaceChildren(...jobs.map(jobRow));
}

// ---- refreshing -----------------------------------------------------------------------

const RUNS_PAGE = 1000; // the most GET /runs answers with

/** Every run, a page of RUNS_PAGE at a time (GET /runs is paginated). */
async function allRuns() {
  const runs = [];
  for (;;) {
    const page = await api(`runs?limit=${RUNS_PAGE}&offset=${runs.length}`);
    runs.push(...page);
    if (page.length < RUNS_PAGE) return runs;
  }
}

async function refresh() {
  try {
    const runs = await allRuns();
    await Promise.all(runs.map(async (run) => {
      const known = state.progress.get(run.id);
      if (known && ENDED.has(run.status) && known.status === run.status) return; // ended: final
      state.progress.set(run.id, await api(`runs/${run.id}`));
    }));
    runs.sort((a, b) => b.id - a.id);
    renderRuns(runs);
    await renderDetail();
    await refreshStudies();
    await refreshJobs();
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

onRobotChange(remember);
const fromHash = /^#run=(\d+)(?:&robot=(\d+))?$/.exec(location.hash);
if (fromHash) {
  state.selected = Number(fromHash[1]);
  if (fromHash[2] !== undefined) showRobot(state.selected, Number(fromHash[2]));
}
refreshNow();
