// udqd design session: linked views over the server's archive snapshot.
// Plotly draws the map, the archive and the designs (the maze with its paths,
// the task's drawings, or the measures); the shop window and the prototypes
// are small SVGs or images (dozens of tiny plots are beyond what plotly does
// smoothly).
"use strict";

const S = {
  task: null, palette: null, maze: null, data: null, status: null,
  selected: new Set(), version: -1, canUndo: false,
  hover: null, colorBy: "raw_objective", decisions: [],
  rowOf: new Map(), pathCache: new Map(), drawCache: new Map(), background: null,
  keys: { shift: false, alt: false }, dragKeys: null, axes: [0, 1], prototypes: null,
  events: null, fetching: false, refetch: false, applyStart: null,
};
const timings = { load_ms: null, map_react_ms: [], apply_to_view_ms: null };
window.udqd = { S, timings, ready: false };

const $ = (id) => document.getElementById(id);
const MAP = "map", GRID = "grid", MAZE = "maze";
const PLOT_CONFIG = { responsive: true, displaylogo: false, scrollZoom: true,
                      modeBarButtonsToRemove: ["autoScale2d", "toImage"] };
const MAX_DRAWN_PATHS = 300, MAX_THUMBS = 48, MAX_DRAWN_DESIGNS = 60, MAX_PROTOTYPES = 24;

// ---- server ------------------------------------------------------------
// The per-launch token: the address `udqd ui` printed carries it (?token=...);
// the tab keeps it (sessionStorage) and takes it out of the address bar.
const TOKEN = (() => {
  const url = new URL(window.location.href), t = url.searchParams.get("token");
  if (t) {
    sessionStorage.setItem("udqd-token", t);
    url.searchParams.delete("token");
    history.replaceState(null, "", url.pathname + url.search + url.hash);
  }
  return t || sessionStorage.getItem("udqd-token") || "";
})();
async function api(method, path, body) {
  const opt = { method, headers: { Authorization: `Bearer ${TOKEN}` } };
  if (method !== "GET") {  // every change is JSON (the server refuses anything else)
    opt.headers["Content-Type"] = "application/json";
    opt.body = JSON.stringify(body === undefined ? {} : body);
  }
  const r = await fetch(path, opt);
  const type = r.headers.get("Content-Type") || "";
  const payload = type.includes("json") ? await r.json() : await r.blob();
  if (!r.ok) {
    let d = payload && payload.detail;
    if (Array.isArray(d)) d = d.map((e) => `${(e.loc || []).join(".")}: ${e.msg}`).join("; ");
    const err = new Error(d || `${r.status} ${r.statusText}`);
    err.status = r.status;
    throw err;
  }
  return payload;
}
function message(text, ok) { const m = $("msg"); m.textContent = text || ""; m.className = ok ? "ok" : ""; }
async function guarded(fn) { try { message(""); return await fn(); } catch (e) { message(e.message); } }

// ---- colours -----------------------------------------------------------
function colorOptions() {
  const opts = [["raw_objective", "raw objective"], ["objective", "penalised objective"]];
  if (S.task.has_exits) opts.push(["exit", "ring-1 exit"]);
  if (S.data && S.data.columns.drift) opts.push(["drift", "drift to the active decisions"]);
  S.decisions.forEach((d) => opts.push([`decision:${d.k}`, `selected in decision ${d.k}`]));
  const sel = $("color-by"), keep = S.colorBy;
  sel.innerHTML = opts.map(([v, t]) => `<option value="${v}">${t}</option>`).join("");
  S.colorBy = opts.some(([v]) => v === keep) ? keep : "raw_objective";
  sel.value = S.colorBy;
}

// -> {color, colorscale?, cmin?, cmax?, legend: [[name, colour]], title}
function coloring() {
  const c = S.data.columns, P = S.palette, by = S.colorBy;
  if (by === "exit" && c.exit) {
    return { color: c.exit.map((e) => P.exits[Math.min(e, 3)] || P.exits[0]),
             legend: P.exits.map((col, i) => [i ? `exit ${i}` : "no exit", col]) };
  }
  if (by.startsWith("decision:")) {
    const m = S.data.membership[+by.split(":")[1]] || [];
    const cols = [P.not_member, P.selection.deselected, P.selection.selected];
    return { color: m.map((v) => cols[v]),
             legend: [["selected then", cols[2]], ["deselected then", cols[1]], ["not in that archive", cols[0]]] };
  }
  const values = by === "drift" ? c.drift : (by === "objective" ? c.objective : c.raw_objective);
  const cmap = by === "drift" ? P.drift_cmap : P.objective_cmap;
  const scale = cmap.charAt(0).toUpperCase() + cmap.slice(1);
  return { color: values, colorscale: scale, cmin: by === "drift" ? 0 : undefined,
           cmax: by === "drift" ? 1 : undefined, legend: [],
           title: { drift: "drift", objective: "penalised objective" }[by] || "raw objective" };
}

function mainTrace(x, y, col, symbol, size, showScale) {
  const c = S.data.columns;
  const marker = { color: col.color, size, symbol, line: { width: 0 } };
  if (col.colorscale) {
    Object.assign(marker, { colorscale: col.colorscale, cmin: col.cmin, cmax: col.cmax, showscale: showScale,
                            colorbar: { title: { text: col.title || "", side: "right" }, thickness: 12, len: 0.8 } });
  }
  return { type: "scattergl", mode: "markers", x, y, customdata: c.cell, marker, name: "elites",
           showlegend: false, text: hoverTexts(), hovertemplate: "%{text}<extra></extra>",
           selected: { marker: { opacity: 1 } }, unselected: { marker: { opacity: 1 } } };
}
// The selection overlay: open markers around the selected elites. (SVG: plotly's
// scattergl lasso breaks on gl traces restyled to no points, and in software
// WebGL the SVG trace is the cheaper one to restyle.) The hovered elite is shown
// in the other views with plotly's own hover label (Fx.hover: no redraw).
function overlayTrace(xOf, yOf, size, symbol) {
  const rows = selectedRows();
  return { type: "scatter", mode: "markers", x: rows.map(xOf), y: rows.map(yOf), hoverinfo: "skip", showlegend: true,
           name: "selected", marker: { symbol: symbol + "-open", size: size + 5, color: S.palette.selection.selected,
                                       line: { width: 2 } } };
}
function hoverTexts() {
  const c = S.data.columns;
  return c.cell.map((cell, i) => `cell ${cell} · objective ${c.raw_objective[i].toFixed(1)}` +
    (c.exit ? ` · exit ${c.exit[i] || "none"}` : "") + (c.drift ? ` · drift ${c.drift[i].toFixed(2)}` : ""));
}
function legendTraces(col) {
  return col.legend.map(([name, color]) => ({ type: "scatter", mode: "markers", x: [null], y: [null], name,
                                                marker: { color, size: 9 }, hoverinfo: "skip" }));
}
function selectedRows() {
  const rows = [];
  for (const cell of S.selected) { const r = S.rowOf.get(cell); if (r !== undefined) rows.push(r); }
  return rows;
}

// ---- views -------------------------------------------------------------
function markerSize(n) { return n > 3000 ? 3 : n > 1500 ? 4 : 6; }
const mapX = (r) => S.data.columns.x[r], mapY = (r) => S.data.columns.y[r];
// The archive view: each elite at its cell's centre in measure units, on two
// measures (S.axes; a 1-D archive is a strip at height 0.5).
const geo = () => S.task.archive;
const gridX = (r) => S.data.columns.centre[S.axes[0]][r];
const gridY = (r) => (geo().measure_dim > 1 ? S.data.columns.centre[S.axes[1]][r] : 0.5);
function axisRange(j) { return j === null ? [0, 1] : geo().ranges[j]; }
function gridCellPx() {
  const g = geo(), div = $(GRID);
  const w = (div.clientWidth || 400) - 90, h = (div.clientHeight || 400) - 80;
  if (g.kind === "grid") {
    const dx = g.dims[S.axes[0]], dy = g.measure_dim > 1 ? g.dims[S.axes[1]] : 1;
    return Math.max(1.5, Math.min(w / dx, g.measure_dim > 1 ? h / dy : 14) * 0.92);
  }
  return Math.max(3, Math.min(12, 0.8 * Math.sqrt((w * h) / Math.max(g.cells, 1))));
}
function axesChooser() {
  const g = geo(), box = $("axes");
  if (g.measure_dim <= 2) { box.textContent = ""; return; }
  const opts = (sel) => g.labels.map((l, j) => `<option value="${j}"${j === sel ? " selected" : ""}>${l}</option>`).join("");
  box.innerHTML = `x <select id="axis-x">${opts(S.axes[0])}</select> y <select id="axis-y">${opts(S.axes[1])}</select>`;
  const pick = () => { S.axes = [+$("axis-x").value, +$("axis-y").value]; drawGrid(); };
  $("axis-x").onchange = pick; $("axis-y").onchange = pick;
}

function drawMap() {
  const c = S.data.columns, col = coloring(), size = markerSize(c.cell.length);
  const traces = [mainTrace(c.x, c.y, col, "circle", size, true), overlayTrace(mapX, mapY, size, "circle"),
                  ...legendTraces(col)];
  const layout = { margin: { l: 10, r: 10, t: 10, b: 10 }, dragmode: "lasso", uirevision: S.data.version,
                   xaxis: { showticklabels: false, zeroline: false, showgrid: false },
                   yaxis: { showticklabels: false, zeroline: false, showgrid: false },
                   legend: { orientation: "h", y: -0.02 }, selections: [], hovermode: "closest",
                   annotations: c.cell.length ? [] : [note("no elites yet: illuminate first")] };
  const t0 = performance.now();
  Plotly.react(MAP, traces, layout, PLOT_CONFIG);
  timings.map_react_ms.push(performance.now() - t0);
}

function voronoiTrace() {
  const e = geo().edges;
  if (!e || geo().measure_dim !== 2) return null;
  const x = [], y = [];
  for (const [x0, y0, x1, y1] of e) { x.push(x0, x1, null); y.push(y0, y1, null); }
  return { type: "scattergl", mode: "lines", x, y, line: { color: "#d0d0d0", width: 1 }, hoverinfo: "skip",
           showlegend: false };
}
function drawGrid() {
  const g = geo(), c = S.data.columns, col = coloring(), size = gridCellPx(), n = c.cell.length;
  const rows = [...Array(n).keys()], one = g.measure_dim === 1;
  const symbol = g.kind === "grid" ? "square" : "circle";
  const traces = [mainTrace(rows.map(gridX), rows.map(gridY), col, symbol, size, true),
                  overlayTrace(gridX, gridY, Math.max(size, 4), symbol), ...legendTraces(col)];
  const edges = voronoiTrace();
  if (edges) traces.push(edges);  // after the elites: trace 0 stays the one selections read
  const [x0, x1] = axisRange(S.axes[0]), [y0, y1] = one ? [0, 1] : axisRange(S.axes[1]);
  // the maze tasks' y measure points down, as in the maze
  const yr = S.task.has_maze ? [y1, y0] : [y0, y1];
  const layout = { margin: { l: 50, r: 10, t: 28, b: 44 }, dragmode: "lasso", uirevision: `${S.data.version}:${S.axes}`,
                   xaxis: { range: [x0, x1], title: { text: g.labels[S.axes[0]], standoff: 4 }, showgrid: false,
                            zeroline: false, constrain: "domain" },
                   yaxis: { range: yr, title: { text: one ? "" : g.labels[S.axes[1]], standoff: 4 }, showgrid: false,
                            zeroline: false, showticklabels: !one, scaleanchor: one ? undefined : "x",
                            scaleratio: one ? undefined : (x1 - x0) / (y1 - y0), constrain: "domain" },
                   plot_bgcolor: "#fff", legend: { orientation: "h", x: 0, y: 1.0, yanchor: "bottom" },
                   selections: [], hovermode: "closest",
                   annotations: n ? [] : [note("no elites yet: illuminate first")],
                   shapes: [{ type: "rect", x0, x1, y0: yr[0], y1: yr[1], line: { color: "#ccc", width: 1 } }] };
  Plotly.react(GRID, traces, layout, PLOT_CONFIG);
}

function mazeBase() {
  const m = S.maze, P = S.palette, fx = [], fy = [], lx = [], ly = [];
  for (const w of m.walls) {
    const tx = w.closed ? fx : lx, ty = w.closed ? fy : ly;
    for (const [x, y] of w.points) { tx.push(x); ty.push(y); }
    tx.push(null); ty.push(null);
  }
  return [
    { type: "scatter", mode: "lines", x: fx, y: fy, fill: "toself", fillcolor: P.wall, line: { color: P.wall, width: 0.5 },
      hoverinfo: "skip", showlegend: false },
    { type: "scatter", mode: "lines", x: lx, y: ly, line: { color: P.wall, width: 2 }, hoverinfo: "skip", showlegend: false },
    { type: "scatter", mode: "text+markers", x: m.exits.map((e) => e.x), y: m.exits.map((e) => e.y),
      text: m.exits.map((e) => String(e.exit)), textfont: { size: 9 }, hoverinfo: "skip", showlegend: false,
      marker: { size: 13, color: "#fff", line: { color: "#888", width: 1 } } },
    { type: "scatter", mode: "markers", x: [m.start[0]], y: [m.start[1]], marker: { color: "#000", size: 6 },
      hoverinfo: "skip", showlegend: false },
  ];
}
function pathTrace(paths, color, width, opacity, name) {
  const x = [], y = [];
  for (const p of paths) { for (const [a, b] of p) { x.push(a); y.push(b); } x.push(null); y.push(null); }
  return { type: "scatter", mode: "lines", x, y, line: { color, width }, opacity, hoverinfo: "skip",
           name, showlegend: true };
}
function hoverShapes() {
  if (S.hover === null) return [];
  const line = { color: S.palette.hover, width: 3 }, path = (p) => "M" + p.map(([x, y]) => `${x},${y}`).join("L");
  if (S.task.has_maze) {
    const p = S.pathCache.get(S.hover);
    return p ? [{ type: "path", path: path(p), layer: "above", line }] : [];
  }
  const d = S.drawCache.get(S.hover);
  if (!d || d.kind !== "lines") return [];
  return d.lines.map((p) => ({ type: "path", path: path(p), layer: "above", line }));
}
async function drawMaze() {
  const sel = [...S.selected].slice(0, MAX_DRAWN_PATHS);
  await fetchPaths(sel);
  const P = S.palette, [w, h] = S.maze.size;
  const traces = [...mazeBase(),
    pathTrace(sel.map((c) => S.pathCache.get(c)).filter(Boolean), P.selection.selected, 1, 0.6,
              S.selected.size > MAX_DRAWN_PATHS ? `selected (first ${MAX_DRAWN_PATHS})` : "selected"),
    { type: "scatter", mode: "lines", x: [null], y: [null], line: { color: P.hover, width: 3 }, name: "hovered" }];
  const layout = { margin: { l: 5, r: 5, t: 5, b: 5 }, dragmode: "pan", uirevision: "maze", shapes: hoverShapes(),
                   xaxis: { range: [0, w], visible: false }, yaxis: { range: [h, 0], visible: false, scaleanchor: "x" },
                   legend: { orientation: "h", y: -0.02 }, plot_bgcolor: "#fff" };
  Plotly.react(MAZE, traces, layout, PLOT_CONFIG);
}
async function fetchPaths(cells) {
  const version = S.data.version;
  const missing = cells.filter((c) => !S.pathCache.has(c));
  if (!missing.length) return;
  const r = await api("POST", "/api/paths", { cells: missing, max_points: 200 });
  if (r.version !== version) return;
  r.cells.forEach((c, i) => S.pathCache.set(c, r.paths[i]));
}
// The task's drawings (or its genomes as parallel coordinates), cached per archive version.
async function fetchDrawings(cells) {
  const version = S.data.version;
  const missing = [...new Set(cells)].filter((c) => !S.drawCache.has(c) && S.rowOf.has(c));
  for (let i = 0; i < missing.length; i += 500) {
    const r = await api("POST", "/api/drawings", { cells: missing.slice(i, i + 500), max_points: 200 });
    if (r.version !== version) return;
    if (r.background) S.background = r.background;
    r.cells.forEach((c, k) => S.drawCache.set(c, r.drawings[k]));
  }
}
// The designs view of a task without a maze: the selected elites' drawings
// overlaid, the hovered one on top; a task that draws nothing shows its measures.
async function drawDesigns() {
  if (S.task.has_maze) return drawMaze();
  if (!S.task.draws) return drawMeasures();
  const sel = [...S.selected].slice(0, MAX_DRAWN_DESIGNS);
  await fetchDrawings(S.hover === null ? sel : sel.concat([S.hover]));
  const ds = sel.map((c) => S.drawCache.get(c)).filter(Boolean);
  const any = ds[0] || S.drawCache.get(S.hover) || S.drawCache.values().next().value;
  if (any && any.kind === "image") { drawImageDesign(); return; }
  const x = [], y = [];
  for (const d of ds) for (const p of d.lines) { for (const [a, b] of p) { x.push(a); y.push(b); } x.push(null); y.push(null); }
  const P = S.palette, traces = backgroundTraces();
  traces.push({ type: "scatter", mode: "lines", x, y, line: { color: P.selection.selected, width: 1.2 }, opacity: 0.6,
                hoverinfo: "skip", name: S.selected.size > MAX_DRAWN_DESIGNS ? `selected (first ${MAX_DRAWN_DESIGNS})` : "selected" },
              { type: "scatter", mode: "lines", x: [null], y: [null], line: { color: P.hover, width: 3 }, name: "hovered" });
  const b = any ? any.bounds : [0, 1, 0, 1], down = any ? any.y_down : false;
  const layout = { margin: { l: 5, r: 5, t: 5, b: 5 }, dragmode: "pan", uirevision: "designs", shapes: hoverShapes(),
                   xaxis: { range: [b[0], b[1]], visible: false },
                   yaxis: { range: down ? [b[3], b[2]] : [b[2], b[3]], visible: false, scaleanchor: "x" },
                   legend: { orientation: "h", y: -0.02 }, plot_bgcolor: "#fff",
                   annotations: ds.length || S.hover !== null ? [] : [note("select or hover elites to see their designs")] };
  Plotly.react(MAZE, traces, layout, PLOT_CONFIG);
}
function backgroundTraces() {
  if (!S.background) return [];
  const fx = [], fy = [], lx = [], ly = [];
  for (const p of S.background) {
    const closed = p.length > 2 && p[0][0] === p[p.length - 1][0] && p[0][1] === p[p.length - 1][1];
    const tx = closed ? fx : lx, ty = closed ? fy : ly;
    for (const [a, b] of p) { tx.push(a); ty.push(b); }
    tx.push(null); ty.push(null);
  }
  const w = S.palette.wall;
  return [{ type: "scatter", mode: "lines", x: fx, y: fy, fill: "toself", fillcolor: w, line: { color: w, width: 0.5 },
            hoverinfo: "skip", showlegend: false },
          { type: "scatter", mode: "lines", x: lx, y: ly, line: { color: w, width: 2 }, hoverinfo: "skip", showlegend: false }];
}
function drawImageDesign() {
  const cell = S.hover !== null ? S.hover : [...S.selected][0];
  const d = cell === undefined ? null : S.drawCache.get(cell);
  Plotly.purge(MAZE);
  $(MAZE).innerHTML = d && d.kind === "image"
    ? `<img class="design" alt="cell ${cell}" src="${d.png}"><div class="muted">cell ${cell}</div>`
    : `<div class="empty muted">hover or select an elite to see it</div>`;
}
// A task that draws nothing: its elites on their measures (the chosen two).
function drawMeasures() {
  const g = geo(), c = S.data.columns, col = coloring(), one = g.measure_dim === 1;
  const mx = (r) => c.measures[S.axes[0]][r], my = (r) => (one ? 0.5 : c.measures[S.axes[1]][r]);
  const rows = [...Array(c.cell.length).keys()], size = markerSize(rows.length);
  const traces = [mainTrace(rows.map(mx), rows.map(my), col, "circle", size, false),
                  overlayTrace(mx, my, size, "circle")];
  const [x0, x1] = axisRange(S.axes[0]), [y0, y1] = one ? [0, 1] : axisRange(S.axes[1]);
  const layout = { margin: { l: 50, r: 10, t: 10, b: 44 }, dragmode: "lasso", uirevision: `m:${S.data.version}:${S.axes}`,
                   xaxis: { range: [x0, x1], title: { text: g.labels[S.axes[0]], standoff: 4 }, zeroline: false },
                   yaxis: { range: [y0, y1], title: { text: one ? "" : g.labels[S.axes[1]], standoff: 4 }, zeroline: false,
                            showticklabels: !one },
                   plot_bgcolor: "#fff", showlegend: false, selections: [], hovermode: "closest" };
  Plotly.react(MAZE, traces, layout, PLOT_CONFIG);
}
function note(text) {
  return { text, showarrow: false, x: 0.5, y: 0.5, xref: "paper", yref: "paper", font: { size: 14, color: "#777" } };
}

// One small picture of a drawing: SVG for lines (the shared background
// first), an <img> for an image.
function thumbHTML(d, size) {
  if (!d) return `<svg width="${size}" height="${size}"></svg>`;
  if (d.kind === "image") return `<img src="${d.png}" width="${size}" height="${size}" alt="">`;
  const [x0, x1, y0, y1] = d.bounds, w = x1 - x0, h = y1 - y0, P = S.palette;
  const pts = (p) => p.map(([x, y]) => `${+x.toFixed(4)},${+y.toFixed(4)}`).join(" ");
  let body = "";
  for (const p of S.background || []) {
    const closed = p.length > 2 && p[0][0] === p[p.length - 1][0] && p[0][1] === p[p.length - 1][1];
    body += closed ? `<polygon points="${pts(p)}" fill="${P.wall}"/>`
      : `<polyline points="${pts(p)}" fill="none" stroke="${P.wall}" stroke-width="1.5" vector-effect="non-scaling-stroke"/>`;
  }
  d.lines.forEach((p, k) => {
    if (d.closed && k === 0) body += `<polygon points="${pts(p)}" fill="${P.selection.selected}" fill-opacity="0.25"/>`;
    body += `<polyline points="${pts(p)}" fill="none" stroke="${P.selection.selected}" stroke-width="1.6" vector-effect="non-scaling-stroke"/>`;
  });
  // y up: flip inside the frame
  const g = d.y_down ? body : `<g transform="translate(0 ${y0 + y1}) scale(1 -1)">${body}</g>`;
  return `<svg width="${size}" height="${size}" viewBox="${x0} ${y0} ${w} ${h}" preserveAspectRatio="xMidYMid meet">${g}</svg>`;
}
async function drawThumbs() {
  const box = $("thumbs"), cells = [...S.selected].slice(0, MAX_THUMBS);
  $("thumbs-note").textContent = S.selected.size > MAX_THUMBS ? `(first ${MAX_THUMBS} of ${S.selected.size})` : "";
  await fetchDrawings(cells);
  if (!S.selected.size) { box.innerHTML = `<div class="empty muted">select elites to see them here</div>`; return; }
  box.innerHTML = cells.map((c) => `<div class="thumb${c === S.hover ? " hovered" : ""}" data-cell="${c}" title="cell ${c}">` +
    `${thumbHTML(S.drawCache.get(c), 76)}</div>`).join("");
}
// The prototypes: each class of the map by its medoid, with its size.
async function loadPrototypes() {
  const box = $("prototypes");
  if (!S.data || S.data.elites < 5) { box.innerHTML = `<div class="empty muted">illuminate first</div>`; return; }
  const r = await api("GET", "/api/prototypes");
  if (r.version !== S.data.version) return;
  S.prototypes = r;
  const shown = r.classes.slice(0, MAX_PROTOTYPES);
  await fetchDrawings(shown.map((k) => k.cell));
  $("prototypes-note").textContent = `${r.classes.length} classes` + (r.noise ? `, ${r.noise} elites in none` : "") +
    (r.classes.length > MAX_PROTOTYPES ? ` (largest ${MAX_PROTOTYPES} shown)` : "");
  box.innerHTML = shown.map((k, i) => `<div class="thumb proto" data-proto="${i}" data-cell="${k.cell}" ` +
    `title="class of ${k.size} elites: click selects it, shift+click adds it">${thumbHTML(S.drawCache.get(k.cell), 76)}` +
    `<span>${k.size} elites</span></div>`).join("");
}

function drawCounts() {
  const n = S.data ? S.data.columns.cell.length : 0;
  $("n-selected").textContent = S.selected.size;
  $("n-deselected").textContent = n - S.selected.size;
  $("btn-undo").disabled = !S.canUndo;
}

function drawAll() {
  drawMap(); drawGrid(); drawCounts(); drawDesigns().catch((e) => message(e.message));
  drawThumbs().catch((e) => message(e.message));
  loadPrototypes().catch((e) => message(e.message));
  const d = S.data;
  $("map-note").textContent = d.provisional ? "(provisional: new elites at their nearest old elite)"
    : d.placed && d.placed < d.elites ? `(${d.placed} new elites placed into your map; re-map for a new layout)` : "";
  // Right after a seeding decision the archive is only its seeds: say so, lest it read as lost elites.
  const last = S.decisions[S.decisions.length - 1];
  const seedsOnly = last && last.active && last.seeds && last.iteration === d.iteration;
  $("facts").textContent = `iteration ${d.iteration} · generation ${d.generation} · ${d.elites} of ${S.task.cells} cells` +
    (seedsOnly ? ` · the seeds of decision ${last.k}` : "");
  $("facts").title = seedsOnly ? `the archive restarts from the ${d.elites} elites selected in decision ${last.k}: ` +
    "illuminate to grow it from them" : "";
}

// The selection overlay only: one restyle per view, no full redraw.
function drawOverlays() {
  const m = overlayTrace(mapX, mapY, markerSize(S.data.columns.cell.length), "circle");
  const g = overlayTrace(gridX, gridY, Math.max(gridCellPx(), 4), "square");
  Plotly.restyle(MAP, { x: [m.x], y: [m.y] }, [1]);
  Plotly.restyle(GRID, { x: [g.x], y: [g.y] }, [1]);
  if (!S.task.has_maze && !S.task.draws) drawMeasures();
}

// ---- state from the server --------------------------------------------
async function loadArchive() {
  if (S.fetching) { S.refetch = true; return; }
  S.fetching = true;
  try {
    const [data, sel] = await Promise.all([api("GET", "/api/archive"), api("GET", "/api/selection")]);
    if (!S.data || data.version !== S.data.version) { S.pathCache.clear(); S.drawCache.clear(); }
    S.data = data;
    S.rowOf = new Map(data.columns.cell.map((c, i) => [c, i]));
    applySelection(sel, false);
    if (S.hover !== null && !S.rowOf.has(S.hover)) S.hover = null;
    colorOptions();
    drawAll();
    if (S.applyStart !== null) { timings.apply_to_view_ms = performance.now() - S.applyStart; S.applyStart = null; }
  } finally {
    S.fetching = false;
    if (S.refetch) { S.refetch = false; loadArchive(); }
  }
}
function applySelection(sel, redraw = true) {
  S.selected = new Set(sel.cells);
  S.version = sel.version;
  S.canUndo = sel.can_undo;
  if (redraw) {
    drawOverlays(); drawCounts();
    drawDesigns().catch((e) => message(e.message));
    drawThumbs().catch((e) => message(e.message));
  }
}
async function loadDecisions() {
  S.decisions = await api("GET", "/api/decisions");
  const fmt = (v) => (v === null || v === undefined ? "–" : Number(v).toFixed(1));
  const fmt3 = (v) => (v === null || v === undefined ? "–" : Number(v).toFixed(3));
  $("history").querySelector("tbody").innerHTML = S.decisions.map((d) => {
    const b = d.before || {}, a = d.after || {};
    return `<tr class="${d.active ? "" : "retracted"}"><td>${d.k}</td><td>${d.iteration}</td><td>${d.selected} / ${d.members}</td>` +
      `<td>${d.variant}</td><td>${d.space}</td><td>${d.penalty_weight}</td><td>${d.active ? "yes" : "no"}</td><td>${d.exit ?? "–"}</td>` +
      `<td>${fmt(b.correct)}</td><td>${fmt(b.incorrect)}</td><td>${fmt3(b.drift)}</td>` +
      `<td>${fmt(a.correct)}</td><td>${fmt(a.incorrect)}</td><td>${fmt3(a.drift)}</td><td class="summary">${d.summary}</td>` +
      `<td>${d.active ? `<button data-retract="${d.k}">retract</button>` : ""}</td></tr>`;
  }).join("");
  if (S.data) colorOptions();
}

function showStatus(st) {
  S.status = st;
  const job = st.job;
  $("btn-cancel").disabled = !(job && job.kind === "illuminate");
  $("btn-illuminate").disabled = !!job;
  $("btn-apply").disabled = !!job;
  const p = $("progress");
  if (job && job.total) { p.max = job.total; p.value = job.done; } else if (job) { p.removeAttribute("value"); } else { p.max = 1; p.value = 0; }
  $("progress-text").textContent = job ? `${job.kind}: ${job.phase}${job.total ? ` ${job.done} / ${job.total}` : ""}` +
    (job.cancelling ? " (cancelling)" : "") + ` · ${st.elites} elites` : "";
  if (st.error) message(st.error);
  if (S.data && st.view !== S.data.view) loadArchive();
}
function follow() {
  if (S.events) return;
  const es = new EventSource(`/api/events?token=${encodeURIComponent(TOKEN)}`);
  S.events = es;
  es.onmessage = (ev) => {
    const st = JSON.parse(ev.data);
    showStatus(st);
    if (!st.busy) {
      es.close(); S.events = null;
      if (S.task.default_generations && st.iteration > 0) $("generations").value = S.task.default_generations[1];
      loadDecisions().catch((e) => message(e.message));
    }
  };
  es.onerror = () => { es.close(); S.events = null; };
}

// ---- selection edits ----------------------------------------------------
// Edits go to the server one after the other, in the order they were made.
let editChain = Promise.resolve();
function editSelection(op, cells) {
  const run = async () => {
    const body = { op, version: S.version };
    if (cells !== undefined) body.cells = cells;
    applySelection(await api("POST", "/api/selection", body));
  };
  const next = editChain.then(run, run);
  editChain = next.catch(() => {});
  return next;
}
// Hover is linked through plotly's hover labels (map <-> grid) and a shape on
// the maze; changes are coalesced to one per animation frame.
let hoverFrame = null, hoverSource = null;
function setHover(cell, source) {
  if (cell === S.hover) return;
  S.hover = cell;
  hoverSource = source;
  if (hoverFrame === null) hoverFrame = requestAnimationFrame(showHover);
}
async function showHover() {
  hoverFrame = null;
  const cell = S.hover, row = cell === null ? undefined : S.rowOf.get(cell);
  for (const id of [MAP, GRID]) {
    if (id === hoverSource) continue;
    if (row === undefined) Plotly.Fx.unhover(id);
    else Plotly.Fx.hover(id, [{ curveNumber: 0, pointNumber: row }]);
  }
  for (const el of document.querySelectorAll(".thumb")) el.classList.toggle("hovered", +el.dataset.cell === cell);
  if (!S.task.has_maze && !S.task.draws) return;  // the measures view shows plotly's own hover
  try {
    if (cell !== null) await (S.task.has_maze ? fetchPaths([cell]) : fetchDrawings([cell]));
  } catch (e) { return; }
  if (cell !== S.hover) return;
  const d = cell === null ? null : S.drawCache.get(cell);
  if (!S.task.has_maze && d && d.kind === "image") drawImageDesign();
  else if ($(MAZE).layout) Plotly.relayout(MAZE, { shapes: hoverShapes() });
}
function cellsOf(ev) {
  return (ev && ev.points ? ev.points : []).filter((p) => p.curveNumber === 0).map((p) => p.customdata);
}
function wireSelection(div) {
  div.on("plotly_selected", (ev) => {
    if (!ev) return;  // a double click clears plotly's own outline only
    const cells = cellsOf(ev);
    // An empty lasso changes nothing (and clearing plotly's outline below
    // can report one); "clear" empties the selection.
    // The keys held when the drag began: releasing shift a moment before the
    // mouse button must still add, not replace the selection.
    const k = S.dragKeys || S.keys;
    S.dragKeys = null;
    if (!cells.length) return;
    const op = k.alt ? "remove" : k.shift ? "add" : "set";
    Plotly.restyle(div, { selectedpoints: [null] }, [0]);
    Plotly.relayout(div, { selections: [] });
    guarded(() => editSelection(op, cells));
  });
  div.on("plotly_click", (ev) => {
    const cells = cellsOf(ev);
    if (!cells.length) return;
    const e = ev.event || {};
    const op = e.altKey ? "remove" : e.shiftKey ? "add" : "set";
    guarded(() => editSelection(op, cells));
  });
  div.addEventListener("mousedown", (e) => { S.dragKeys = { shift: e.shiftKey, alt: e.altKey }; }, true);
  div.on("plotly_hover", (ev) => { const c = cellsOf(ev); if (c.length) setHover(c[0], div.id); });
  div.on("plotly_unhover", () => { if (hoverSource === div.id) setHover(null, div.id); });
}

// ---- actions -------------------------------------------------------------
async function download(path, name) {
  const blob = await api("GET", path);
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob); a.download = name;
  document.body.appendChild(a); a.click(); a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}
function wireActions() {
  $("color-by").onchange = (e) => { S.colorBy = e.target.value; drawMap(); drawGrid(); };
  $("btn-invert").onclick = () => guarded(() => editSelection("invert"));
  $("btn-clear").onclick = () => guarded(() => editSelection("clear"));
  $("btn-undo").onclick = () => guarded(async () => applySelection(await api("POST", "/api/selection/undo")));
  $("btn-illuminate").onclick = () => guarded(async () => {
    const n = Number($("generations").value);
    showStatus(await api("POST", "/api/illuminate", { generations: n }));
    follow();
  });
  $("btn-cancel").onclick = () => guarded(async () => showStatus(await api("POST", "/api/illuminate/cancel")));
  $("btn-apply").onclick = () => guarded(async () => {
    const w = $("weight").value === "" ? null : Number($("weight").value);
    S.applyStart = performance.now();
    $("btn-apply").disabled = true;
    message("applying: fitting the model of the selection (t-SNE map → GP) …", true);
    try {
      const row = await api("POST", "/api/decisions", { variant: $("variant").value, space: $("space").value, penalty_weight: w, version: S.version,
                                                      cells: [...S.selected] });
      message(`decision ${row.k}: ${row.summary}`, true);
      await loadDecisions();
      await loadArchive();
      showStatus(await api("GET", "/api/status"));
      follow();
    } catch (e) { S.applyStart = null; $("btn-apply").disabled = false; throw e; }
  });
  $("btn-save").onclick = () => guarded(async () => { const r = await api("POST", "/api/save"); message(`saved to ${r.directory}`, true); });
  $("btn-csv").onclick = () => guarded(() => download("/api/export/selection.csv", "selection.csv"));
  $("btn-npy").onclick = () => guarded(() => download("/api/export/genomes.npy", "genomes.npy"));
  $("btn-png").onclick = () => guarded(() => download("/api/export/picture.png", "selection.png"));
  $("history").onclick = (e) => {
    const k = e.target.dataset && e.target.dataset.retract;
    if (k === undefined) return;
    guarded(async () => { await api("POST", `/api/decisions/${k}/retract`); await loadDecisions(); await loadArchive(); });
  };
  $("thumbs").onmouseover = (e) => { const t = e.target.closest(".thumb"); if (t) setHover(+t.dataset.cell, "thumbs"); };
  $("thumbs").onmouseleave = () => setHover(null, "thumbs");
  $("prototypes").onmouseover = (e) => { const t = e.target.closest(".thumb"); if (t) setHover(+t.dataset.cell, "thumbs"); };
  $("prototypes").onmouseleave = () => setHover(null, "thumbs");
  $("prototypes").onclick = (e) => {
    const t = e.target.closest(".proto");
    if (!t || !S.prototypes || S.prototypes.version !== S.version) return;
    const cls = S.prototypes.classes[+t.dataset.proto];
    guarded(() => editSelection(e.shiftKey ? "add" : e.altKey ? "remove" : "set", cls.cells));
  };
  $("btn-remap").onclick = () => guarded(async () => {
    showStatus(await api("POST", "/api/map/remap"));
    follow();
  });
  const keys = (e) => { S.keys.shift = e.shiftKey; S.keys.alt = e.altKey; };
  window.addEventListener("keydown", keys);
  window.addEventListener("keyup", keys);
  window.addEventListener("mousedown", keys, true);
}

async function main() {
  const t0 = performance.now();
  [S.task, S.palette] = await Promise.all([api("GET", "/api/task"), api("GET", "/api/palette")]);
  if (S.task.has_maze) S.maze = await api("GET", "/api/maze");
  $("designs-title").textContent = S.task.has_maze ? "maze" : S.task.draws ? "designs" : "measures";
  $("designs-note").textContent = S.task.has_maze || S.task.draws ? "hovered and selected elites" : "(this task draws no designs)";
  axesChooser();
  $("task-name").textContent = `${S.task.name} (${S.task.type})`;
  $("weight").value = S.task.default_penalty_weight;
  // The decision choices come from the registries (udqd.variants, the task's descriptor).
  // Short names keep the tool bar on one line; the description is the hover text.
  const option = ([value, title]) => { const o = document.createElement("option"); o.value = value; o.textContent = value; o.title = title; return o; };
  $("variant").replaceChildren(...S.task.variants.map((v) => option([v, S.task.variant_descriptions[v] || v])));
  $("variant").value = "combined";
  $("space").replaceChildren(...S.task.spaces.map((v) => option([v, v])));
  if (S.task.space && S.task.spaces.includes(S.task.space)) $("space").value = S.task.space;
  if (S.task.default_generations) $("generations").value = S.task.default_generations[0];
  wireActions();
  await loadDecisions();
  await loadArchive();
  [MAP, GRID].forEach((id) => wireSelection($(id)));
  if (!S.task.has_maze && !S.task.draws) wireSelection($(MAZE));
  const st = await api("GET", "/api/status");
  showStatus(st);
  if (st.busy) follow();
  timings.load_ms = performance.now() - t0;
  window.udqd.ready = true;
}
main().catch((e) => message(e.message));
