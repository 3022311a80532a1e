// Line charts drawn as inline SVG: no library, nothing from the internet. Each series is a
// <polyline data-series=KEY> whose points the tests read, plus a dot per point whose title
// is its tooltip.

import { $, int, short } from "./util.js";

// The charts' <svg> elements are in the HTML, so the SVG namespace is read off one of them
// instead of being spelled out as a URL in this file.
const SVG_NS = $("chart-diversity").namespaceURI;

export function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, String(value));
  node.append(...children);
  return node;
}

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

/**
 * A line chart: `series` are {key, label, points: [[x, y]], dots?, titles?, highlight?},
 * `band` [[x, lo, hi]]. A series' `titles` are its dots' tooltips (default: label and
 * value); `highlight` is the index of one point drawn larger (and named `highlightLabel`
 * in the legend); `empty` is what an empty chart says.
 */
export function lineChart(node, { xLabel, yLabel, series, band = [], integerX = false, unit = "",
  empty = "no completed generation yet", highlightLabel = "", bands = [], fromZero = false }) {
  node.setAttribute("viewBox", `0 0 ${W} ${H}`);
  node.replaceChildren();
  const all = series.flatMap((s) => s.points);
  if (all.length === 0) {
    node.append(svg("text", { x: W / 2, y: H / 2, "text-anchor": "middle" }, empty));
    return;
  }
  const xs = all.map((p) => p[0]);
  const x0 = fromZero ? 0 : Math.min(...xs), x1 = Math.max(x0 + 1, ...xs); // one generation: [g, g + 1]
  const spread = [...band, ...bands.flatMap((b) => b.points)].flatMap((b) => [b[1], b[2]]);
  let [y0, y1] = domain([...all.map((p) => p[1]), ...spread], 0.05);
  if (fromZero) y0 = Math.min(0, y0); // a study's curves compare by height: axes from 0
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
  for (const b of bands) { // one band per series (a study's conditions), in its colour
    const upper = b.points.map((p) => `${sx(p[0])},${sy(p[2])}`);
    const lower = b.points.map((p) => `${sx(p[0])},${sy(p[1])}`).reverse();
    node.append(svg("polygon", { class: `band ${b.key}`, "data-band": b.key,
      points: [...upper, ...lower].join(" ") }));
  }
  for (const s of [...series].reverse()) { // the first series is drawn last, on top
    const line = svg("polyline", { class: `line ${s.key}`, "data-series": s.key,
      points: s.points.map(([x, y]) => `${sx(x)},${sy(y)}`).join(" ") });
    const dot = ([x, y], i) => {
      const marked = i === s.highlight;
      return svg("circle", { class: marked ? `${s.key} highlight` : s.key, cx: sx(x), cy: sy(y),
        r: marked ? 5.5 : 2.5, ...(marked ? { "data-testid": "highlight" } : {}) },
      svg("title", {},
        s.titles?.[i] ?? `${s.label} at ${xLabel} ${int(x)}: ${+y.toPrecision(5)}${unit}`));
    };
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
  const marked = series.find((s) => s.highlight !== undefined);
  if (highlightLabel && marked) {
    legend.append(svg("circle", { class: `${marked.key} highlight`, cx: lx + 9, cy: 12, r: 5.5 }),
      svg("text", { x: lx + 22, y: 16 }, highlightLabel));
  }
  node.append(legend);
}
