// The robot panel: one robot of the selected run, opened from the best robots table (or
// from an ancestor in its lineage), with its lineage and learning curve as charts, the
// generations it survived, and its genome and MJCF to download.

import { showChart, showGait, stopGait } from "./media.js";
import { $, api, el, int, jsonDownload, metres } from "./util.js";

const shown = { run: null, id: null, token: 0, changed: () => {} };

/** `callback()` runs whenever another robot is shown or the panel closes. */
export function onRobotChange(callback) {
  shown.changed = callback;
}

/** The robot on show, as {run, id}, or null. */
export const shownRobot = () => (shown.id === null ? null : { run: shown.run, id: shown.id });

/** Show robot `id` of run `run`, or draw it again with fresh data if it is on show. */
export async function showRobot(run, id) {
  const token = ++shown.token;
  const other = shown.run !== run || shown.id !== id;
  Object.assign(shown, { run, id });
  const panel = $("robot");
  panel.hidden = false;
  if (other) {
    delete panel.dataset.robotId; // set again once drawn: what a test waits for
    $("robot-title").textContent = `Robot ${id}`;
    $("robot-message").textContent = "";
    showGait(run, id);
    shown.changed();
  }
  try {
    const [robot, samples] = await Promise.all(
      [api(`runs/${run}/robots/${id}`), api(`runs/${run}/robots/${id}/samples`)]);
    if (token !== shown.token) return; // another robot was asked for meanwhile
    $("robot-message").textContent = "";
    render(run, robot, samples);
    if (other) panel.scrollIntoView({ block: "nearest" }); // below the table: bring it up
  } catch (error) {
    if (token === shown.token) $("robot-message").textContent = error.message;
  }
}

export function hideRobot() {
  shown.token += 1;
  const was = shown.id !== null;
  Object.assign(shown, { run: null, id: null });
  $("robot").hidden = true;
  stopGait();
  if (was) shown.changed();
}

/** "0–3, 5, 7–8": the generations as runs of consecutive ones. */
function ranges(generations) {
  const spans = [];
  for (const g of generations) {
    const last = spans[spans.length - 1];
    if (last && g === last[1] + 1) last[1] = g;
    else spans.push([g, g]);
  }
  return spans.map(([a, b]) => (a === b ? `${a}` : `${a}–${b}`)).join(", ");
}

function survival(robot) {
  const n = robot.survived.length;
  if (n > 0) {
    return `In the population of generation${n > 1 ? "s" : ""} ${ranges(robot.survived)} ` +
      `(${n} generation${n > 1 ? "s" : ""}).`;
  }
  return robot.status === "pending" ? "Not evaluated yet."
    : "Never in a population: it did not survive its generation's selection.";
}

function facts(robot, samples) {
  const first = samples[0]?.fitness;
  const gain = first === undefined || robot.fitness === null ? null : robot.fitness - first;
  return [
    ["born", `generation ${robot.generation}`],
    ["parent", robot.parent_id === null ? "none (initial population)" : `robot ${robot.parent_id}`],
    ["status", robot.status], ["fitness", `${metres(robot.fitness)} m`],
    // What learning added: the best sample over sample 0, the genome's own controller.
    ["learning gain", gain === null ? null : `${gain >= 0 ? "+" : ""}${metres(gain)} m`],
    ["evaluations", robot.evaluations === null ? null : int(robot.evaluations)],
    ["unstable samples", robot.unstable_samples || null],
  ].filter(([, v]) => v !== null && v !== undefined);
}

/** The lineage's fitness by generation and the learning curve, drawn by the server. */
function drawCharts(run, robot) {
  for (const name of ["lineage", "learning"]) {
    showChart($(`chart-${name}`), `runs/${run}/robots/${robot.robot_id}/charts/${name}.svg`)
      .catch((error) => { $("robot-message").textContent = error.message; });
  }
}

/** Each ancestor as a button that opens its own panel, nearest first. */
function lineagePath(run, robot) {
  if (robot.lineage.length === 0) return ["Lineage: none, it is of the initial population."];
  const link = (a) => {
    const button = el("button", { type: "button", class: "link", "data-testid": "lineage-link",
      "data-robot-id": a.robot_id, title: `open robot ${a.robot_id}` },
    `${a.robot_id} (gen ${a.generation}, ${metres(a.fitness)})`);
    button.addEventListener("click", () => showRobot(run, a.robot_id));
    return button;
  };
  return [`Lineage: robot ${robot.robot_id}`, ...robot.lineage.flatMap((a) => [" ← ", link(a)])];
}

function downloads(run, robot) {
  const base = `run-${run}-robot-${robot.robot_id}`;
  const genome = jsonDownload(robot.genome, `${base}.json`,
    { "data-testid": "robot-download-genome" }, "genome as born");
  const learned = robot.learned_genome === null ? [] : [" · ", jsonDownload(robot.learned_genome,
    `${base}-learned.json`, { "data-testid": "robot-download-learned" }, "learned genome")];
  const mjcf = el("a", { href: `runs/${run}/robots/${robot.robot_id}/mjcf`, download: `${base}.xml`,
    "data-testid": "robot-download-mjcf" }, "MJCF");
  return ["Download: ", genome, ...learned, " · ", mjcf, " (open in MuJoCo: ",
    el("code", {}, `python -m mujoco.viewer --mjcf ${base}.xml`), ")"];
}

function render(run, robot, samples) {
  $("robot-title").textContent = `Robot ${robot.robot_id} of run ${run}`;
  $("robot-facts").replaceChildren(...facts(robot, samples).map(([k, v]) =>
    el("div", {}, el("dt", {}, k), el("dd", { "data-fact": k }, String(v)))));
  drawCharts(run, robot);
  $("robot-lineage").replaceChildren(...lineagePath(run, robot));
  $("robot-survived").textContent = survival(robot);
  $("robot-survived").dataset.generations = robot.survived.join(",");
  $("robot-downloads").replaceChildren(...downloads(run, robot));
  $("robot").dataset.robotId = robot.robot_id;
  $("robot").dataset.samples = samples.length;
}

$("robot-close").addEventListener("click", hideRobot);
