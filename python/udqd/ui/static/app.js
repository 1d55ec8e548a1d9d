// udqd design session: linked views over the server's archive snapshot.
// Plotly draws the map, the grid and the maze; the thumbnails are small SVGs
// (dozens of tiny plots are beyond what plotly does smoothly).
"use strict";

const S = {
  task: null, palette: null, maze: null, data: null, status: null,
  selected: new Set(), version: -1, canUndo: false,
  hover: null, colorBy: "raw_objective", decisions: [],
  rowOf: new Map(), pathCache: new Map(), keys: { shift: false, alt: false },
  events: null, fetching: false, refetch: false, applyStart: null,
};
const timings = { load_ms: null, map_react_ms: [], apply_to_view_ms: null };
window.udqd = { S, timings, ready: false };

const $ = (id) => document.getElementById(id);
const MAP = "map", GRID = "grid", MAZE = "maze";
const PLOT_CONFIG = { responsive: true, displaylogo: false, scrollZoom: true,
                      modeBarButtonsToRemove: ["autoScale2d", "toImage"] };
const MAX_DRAWN_PATHS = 300, MAX_THUMBS = 48;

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
const gridX = (r) => S.data.columns.col[r] + 0.5, gridY = (r) => S.data.columns.row[r] + 0.5;

function gridCellPx() {
  const div = $(GRID), [dx, dy] = S.task.dims;
  const w = (div.clientWidth || 400) - 90, h = (div.clientHeight || 400) - 60;
  return Math.max(1.5, Math.min(w / dx, h / dy) * 0.92);
}

function drawMap() {
  const c = S.data.columns, col = coloring(), size = markerSize(c.cell.length);
  const traces = [mainTrace(c.x, c.y, col, "circle", size, true), overlayTrace(mapX, mapY, size, "circle"),
                  ...legendTraces(col)];
  const layout = { margin: { l: 10, r: 10, t: 10, b: 10 }, dragmode: "lasso", uirevision: S.data.version,
                   xaxis: { showticklabels: false, zeroline: false, showgrid: false },
                   yaxis: { showticklabels: false, zeroline: false, showgrid: false },
                   legend: { orientation: "h", y: -0.02 }, selections: [], hovermode: "closest" };
  const t0 = performance.now();
  Plotly.react(MAP, traces, layout, PLOT_CONFIG);
  timings.map_react_ms.push(performance.now() - t0);
}

function drawGrid() {
  const c = S.data.columns, col = coloring(), [dx, dy] = S.task.dims, size = gridCellPx();
  const gx = c.col.map((v) => v + 0.5), gy = c.row.map((v) => v + 0.5);
  const traces = [mainTrace(gx, gy, col, "square", size, true), overlayTrace(gridX, gridY, Math.max(size, 4), "square"),
                  ...legendTraces(col)];
  const layout = { margin: { l: 40, r: 10, t: 10, b: 40 }, dragmode: "lasso", uirevision: S.data.version,
                   xaxis: { range: [0, dx], title: { text: "measure 0 (x)" }, showgrid: false, zeroline: false, constrain: "domain" },
                   yaxis: { range: [dy, 0], title: { text: "measure 1 (y)" }, showgrid: false, zeroline: false,
                            scaleanchor: "x", constrain: "domain" },
                   plot_bgcolor: "#fff", legend: { orientation: "h", y: -0.12 }, selections: [], hovermode: "closest",
                   shapes: [{ type: "rect", x0: 0, x1: dx, y0: 0, y1: dy, line: { color: "#ccc", width: 1 } }] };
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
  const p = S.hover === null ? null : S.pathCache.get(S.hover);
  if (!p) return [];
  return [{ type: "path", path: "M" + p.map(([x, y]) => `${x},${y}`).join("L"), layer: "above",
            line: { color: S.palette.hover, width: 3 } }];
}
async function drawMaze() {
  if (!S.task.has_maze) { $(MAZE).textContent = "this task has no maze"; return; }
  const sel = [...S.selected].slice(0, MAX_DRAWN_PATHS);
  await fetchPaths(sel);
  drawThumbs();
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

function drawThumbs() {
  const box = $("thumbs"), cells = [...S.selected].slice(0, MAX_THUMBS);
  $("thumbs-note").textContent = S.selected.size > MAX_THUMBS ? `(first ${MAX_THUMBS} of ${S.selected.size})` : "";
  if (!S.task.has_maze) { box.textContent = ""; return; }
  const [w, h] = S.maze.size, P = S.palette;
  const walls = S.maze.walls.map((wl) => {
    const pts = wl.points.map(([x, y]) => `${x.toFixed(0)},${y.toFixed(0)}`).join(" ");
    return wl.closed ? `<polygon points="${pts}" fill="${P.wall}"/>` : `<polyline points="${pts}" fill="none" stroke="${P.wall}" stroke-width="4"/>`;
  }).join("");
  box.innerHTML = cells.map((c) => {
    const p = S.pathCache.get(c) || [];
    const pts = p.map(([x, y]) => `${x.toFixed(1)},${y.toFixed(1)}`).join(" ");
    return `<svg data-cell="${c}" width="76" height="76" viewBox="0 0 ${w} ${h}"${c === S.hover ? ' class="hovered"' : ""}>` +
      `<title>cell ${c}</title>${walls}<polyline points="${pts}" fill="none" stroke="${P.selection.selected}" stroke-width="6"/></svg>`;
  }).join("");
}

function drawCounts() {
  const n = S.data ? S.data.columns.cell.length : 0;
  $("n-selected").textContent = S.selected.size;
  $("n-deselected").textContent = n - S.selected.size;
  $("btn-undo").disabled = !S.canUndo;
}

function drawAll() {
  drawMap(); drawGrid(); drawCounts(); drawMaze().catch((e) => message(e.message));
  const d = S.data;
  $("map-note").textContent = d.provisional ? "(provisional: new elites at their nearest old elite; t-SNE follows)" : "";
  $("facts").textContent = `iteration ${d.iteration} · generation ${d.generation} · ${d.elites} of ${S.task.cells} cells`;
}

// The selection overlay only: one restyle per view, no full redraw.
function drawOverlays() {
  const m = overlayTrace(mapX, mapY, markerSize(S.data.columns.cell.length), "circle");
  const g = overlayTrace(gridX, gridY, Math.max(gridCellPx(), 4), "square");
  Plotly.restyle(MAP, { x: [m.x], y: [m.y] }, [1]);
  Plotly.restyle(GRID, { x: [g.x], y: [g.y] }, [1]);
}

// ---- state from the server --------------------------------------------
async function loadArchive() {
  if (S.fetching) { S.refetch = true; return; }
  S.fetching = true;
  try {
    const [data, sel] = await Promise.all([api("GET", "/api/archive"), api("GET", "/api/selection")]);
    if (!S.data || data.version !== S.data.version) S.pathCache.clear();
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
  if (redraw) { drawOverlays(); drawCounts(); drawMaze().catch((e) => message(e.message)); }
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
      `<td>${fmt(a.correct)}</td><td>${fmt(a.incorrect)}</td><td>${fmt3(a.drift)}</td>` +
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
  for (const el of $("thumbs").querySelectorAll("svg")) el.classList.toggle("hovered", +el.dataset.cell === cell);
  if (!S.task.has_maze) return;
  if (cell !== null) { try { await fetchPaths([cell]); } catch (e) { return; } }
  if (cell === S.hover) Plotly.relayout(MAZE, { shapes: hoverShapes() });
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
    if (!cells.length) return;
    const op = S.keys.alt ? "remove" : S.keys.shift ? "add" : "set";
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
      message(`decision ${row.k}: ${row.selected} of ${row.members} elites, ${row.variant}, w_p ${row.penalty_weight}`, true);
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
  $("thumbs").onmouseover = (e) => { const svg = e.target.closest("svg"); if (svg) setHover(+svg.dataset.cell, "thumbs"); };
  $("thumbs").onmouseleave = () => setHover(null, "thumbs");
  const keys = (e) => { S.keys.shift = e.shiftKey; S.keys.alt = e.altKey; };
  window.addEventListener("keydown", keys);
  window.addEventListener("keyup", keys);
  window.addEventListener("mousedown", keys, true);
}

async function main() {
  const t0 = performance.now();
  [S.task, S.palette] = await Promise.all([api("GET", "/api/task"), api("GET", "/api/palette")]);
  if (S.task.has_maze) S.maze = await api("GET", "/api/maze");
  $("task-name").textContent = `${S.task.name} (${S.task.type})`;
  $("weight").value = S.task.default_penalty_weight;
  // The decision choices come from the registries (udqd.variants, the task's descriptor).
  // Short names keep the tool bar on one line; the description is the hover text.
  const option = ([value, title]) => { const o = document.createElement("option"); o.value = value; o.textContent = value; o.title = title; return o; };
  $("variant").replaceChildren(...S.task.variants.map((v) => option([v, S.task.variant_descriptions[v] || v])));
  $("variant").value = "combined";
  $("space").replaceChildren(...S.task.spaces.map((v) => option([v, v])));
  if (S.task.default_generations) $("generations").value = S.task.default_generations[0];
  wireActions();
  await loadDecisions();
  await loadArchive();
  [MAP, GRID].forEach((id) => wireSelection($(id)));
  const st = await api("GET", "/api/status");
  showStatus(st);
  if (st.busy) follow();
  timings.load_ms = performance.now() - t0;
  window.udqd.ready = true;
}
main().catch((e) => message(e.message));
