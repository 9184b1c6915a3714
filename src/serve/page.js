// edgelit studio: the operator's page. Plain JavaScript, no build step; every action is one call
// of the JSON API (README.md, `edgelit serve`).
"use strict";
const $ = (id) => document.getElementById(id);
const state = {
  scan: null, report: null, views: [], view: "auto", job: null, events: null, profile: null, workArea: [400, 400],
};

function say(text, bad) {
  const m = $("message");
  m.textContent = text || "";
  m.className = bad ? "bad" : "";
}

async function api(method, path, body, raw) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    if (raw) {
      init.body = body;
    } else {
      init.body = JSON.stringify(body);
      init.headers["Content-Type"] = "application/json";
    }
  }
  const r = await fetch(path, init);
  const type = r.headers.get("Content-Type") || "";
  const data = type.includes("json") ? await r.json() : await r.text();
  if (!r.ok) throw new Error((data && data.error) || r.status + " " + r.statusText);
  return data;
}

function duration(s) {
  if (s === null || s === undefined || !isFinite(s)) return "—";
  s = Math.round(s);
  if (s < 60) return s + " s";
  if (s < 3600) return Math.floor(s / 60) + " min " + String(s % 60).padStart(2, "0") + " s";
  return Math.floor(s / 3600) + " h " + String(Math.floor((s % 3600) / 60)).padStart(2, "0") + " min";
}

// ---- tabs
document.querySelectorAll(".tab").forEach((b) =>
  b.addEventListener("click", () => {
    document.querySelectorAll(".tab, .panel").forEach((e) => e.classList.remove("active"));
    b.classList.add("active");
    $(b.dataset.tab).classList.add("active");
    if (b.dataset.tab === "technician") loadProfiles().then(loadCalibrationChoices);
  })
);

// ---- scans
async function upload(file) {
  $("scan-progress").hidden = false;
  $("scan-status").textContent = "uploading " + file.name + "…";
  try {
    const r = await api("POST", "/api/scans?name=" + encodeURIComponent(file.name), file, true);
    $("scan-status").textContent = file.name + ": " + r.triangles + " triangles; the stages run…";
    await follow(r.id);
  } catch (e) {
    $("scan-status").textContent = e.message;
    say(e.message, true);
  }
}

async function follow(id) {
  $("scan-progress").hidden = false;
  for (;;) {
    const s = await api("GET", "/api/scans/" + id);
    if (s.stage === "ready") {
      $("scan-progress").hidden = true;
      state.scan = id;
      showScan(s);
      refreshRecent();
      return;
    }
    if (s.stage === "failed") {
      $("scan-status").textContent = s.name + ": " + s.error;
      say(s.error, true);
      return;
    }
    await new Promise((r) => setTimeout(r, 250));
  }
}

function showScan(s) {
  const f = s.settings.flags;
  $("plate").value = f.plate || "150x200";
  $("outline_offset").value = f.outline_offset !== undefined ? f.outline_offset : 4;
  $("base_tab").value = f.base_tab || "60x8";
  $("mirror").checked = !!f.mirror;
  $("style").value = f.style || "slices";
  $("spacing").value = f.spacing !== undefined ? f.spacing : 3;
  const kinds = (f.lines || "contours").split(",");
  document.querySelectorAll("#line-kinds input").forEach((c) => (c.checked = kinds.includes(c.value)));
  state.view = f.view || "auto";
  $("view").value = [...$("view").options].some((o) => o.value === state.view) ? state.view : "custom";
  if ($("view").value === "custom") $("view-angles").value = state.view;
  showViews(s.report.views || []);
  if (s.settings.profile) $("profile").value = s.settings.profile;
  loadMaterials(s.settings.profile, s.settings.material);
  showReport(s.report);
}

// The candidate views sheet (GET /api/scans/{id}/views.png) and one button per view, in the
// sheet's order (the report's "views"); a click on either uses that view.
function showViews(views) {
  state.views = views;
  const img = $("views-img"), list = $("views-list");
  list.innerHTML = "";
  if (!views.length) {
    img.hidden = true;
    $("views-note").hidden = false;
    return;
  }
  $("views-note").hidden = true;
  img.hidden = false;
  img.src = "/api/scans/" + state.scan + "/views.png?t=" + Date.now();
  views.forEach((v, i) => {
    const b = document.createElement("button");
    b.className = "view-pick";
    b.dataset.view = v.name;
    b.textContent = "#" + (i + 1) + " " + v.name + (v.chosen ? " (auto)" : "");
    b.title = "score " + v.score.toFixed(4);
    b.onclick = () => pickView(v.name);
    list.append(b);
  });
  markView();
}

// The sheet is a grid of at most four columns of equal cells (preview::render_views_sheet).
$("views-img").addEventListener("click", (e) => {
  const img = e.target, n = state.views.length;
  if (!n) return;
  const cols = Math.min(n, 4), rows = Math.ceil(n / cols);
  const r = img.getBoundingClientRect();
  const col = Math.min(cols - 1, Math.floor(((e.clientX - r.left) / r.width) * cols));
  const row = Math.min(rows - 1, Math.floor(((e.clientY - r.top) / r.height) * rows));
  const i = row * cols + col;
  if (i < n) pickView(state.views[i].name);
});

function pickView(name) {
  $("view").value = [...$("view").options].some((o) => o.value === name) ? name : "auto";
  repattern({ view: name, roll: null });
}

function markView() {
  document.querySelectorAll(".view-pick").forEach((b) => b.classList.toggle("active", b.dataset.view === state.view));
}

const vec = (v) => (v ? "(" + v.map((x) => x.toFixed(2)).join(", ") + ")" : "—");

function showReport(report) {
  state.report = report;
  $("preview").src = "/api/scans/" + state.scan + "/preview.png?t=" + Date.now();
  const p = report.pattern, g = report.gcode, q = report.plate_quality || {};
  const quality =
    q.fill === undefined
      ? "—"
      : "covers " + (100 * q.fill).toFixed(0) + "% of the figure in " + q.pieces + " piece" + (q.pieces === 1 ? "" : "s") +
        (q.specks ? ", " + q.specks + " specks" : "") + (q.warnings && q.warnings.length ? " — " + q.warnings.join("; ") : "");
  const rows = [
    ["view (az, el, roll)", p.view.map((x) => x.toFixed(0) + "°").join(", ")],
    ["view_dir", vec(report.view_dir)],
    ["up_dir", vec(report.up_dir)],
    ["front found by", (report.front_source || "—") + ", up by " + (report.up_source || "—")],
    ["confidence", report.confidence !== undefined ? report.confidence.toFixed(2) : "—"],
    ["style", p.style + ", " + p.spacing_mm + " mm spacing, accents " + p.lines],
    ["plate quality", quality],
    ["plate", p.plate_mm[0] + " × " + p.plate_mm[1] + " mm, scale " + p.scale.toFixed(3)],
    ["engrave", p.engrave_mm.toFixed(0) + " mm in " + p.engrave_segments + " segments"],
    ["cut", p.cut_mm.toFixed(0) + " mm"],
    ["strokes", g.strokes],
    ["estimated time", duration(g.est_seconds)],
    ["preview made in", (report.timings.preview_ready || report.timings.pattern || 0).toFixed(2) + " s"],
  ];
  $("figures").innerHTML = "";
  for (const [k, v] of rows) {
    const dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = k;
    dd.textContent = v;
    $("figures").append(dt, dd);
  }
  const sel = $("view");
  sel.value = [...sel.options].some((o) => o.value === sel.value) ? sel.value : "auto";
  $("figures").dataset.style = p.style;
  $("figures").dataset.view = state.view;
  markView();
  $("start").disabled = false;
}

async function repattern(changes) {
  if (!state.scan) return say("load a scan first", true);
  say("…");
  try {
    const report = await api("POST", "/api/scans/" + state.scan + "/pattern", changes);
    if (changes.view) state.view = changes.view;
    // The server re-draws the sheet after a style, spacing, plate or outline change; its
    // address carries a fresh query, so the browser fetches it again.
    showViews(report.views || []);
    showReport(report);
    say("");
  } catch (e) {
    say(e.message, true);
  }
}

function currentView() {
  const v = state.report ? state.report.pattern.view : [0, 0, 0];
  return { az: v[0], el: v[1], roll: v[2] };
}

function turn(daz, del, droll) {
  const step = Number($("step").value) || 15;
  const v = currentView();
  const el = Math.max(-90, Math.min(90, v.el + del * step));
  let az = v.az + daz * step;
  az = ((((az + 180) % 360) + 360) % 360) - 180;
  const changes = { view: az.toFixed(1) + "," + el.toFixed(1), roll: v.roll + droll * step };
  $("view").value = "custom";
  $("view-angles").value = changes.view;
  repattern(changes);
}

$("file").addEventListener("change", (e) => e.target.files[0] && upload(e.target.files[0]));
const drop = $("drop");
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  if (e.dataTransfer.files[0]) upload(e.dataTransfer.files[0]);
});
$("recent").addEventListener("change", (e) => e.target.value && follow(e.target.value));
$("view").addEventListener("change", (e) => {
  if (e.target.value !== "custom") repattern({ view: e.target.value });
});
$("view-angles").addEventListener("change", (e) => repattern({ view: e.target.value }));
$("style").addEventListener("change", (e) => repattern({ style: e.target.value }));
$("spacing").addEventListener("change", (e) => repattern({ spacing: Number(e.target.value) }));
document.querySelectorAll("#line-kinds input").forEach((c) =>
  c.addEventListener("change", () => {
    const on = [...document.querySelectorAll("#line-kinds input:checked")].map((x) => x.value);
    repattern({ lines: on.length ? on.join(",") : "none" });
  })
);
$("turn-left").onclick = () => turn(-1, 0, 0);
$("turn-right").onclick = () => turn(1, 0, 0);
$("turn-up").onclick = () => turn(0, 1, 0);
$("turn-down").onclick = () => turn(0, -1, 0);
$("roll-ccw").onclick = () => turn(0, 0, 1);
$("roll-cw").onclick = () => turn(0, 0, -1);
$("apply").onclick = () =>
  repattern({
    plate: $("plate").value,
    outline_offset: Number($("outline_offset").value),
    base_tab: $("base_tab").value,
    mirror: $("mirror").checked,
    profile: $("profile").value,
    material: $("material").value,
  });

async function refreshRecent() {
  const r = await api("GET", "/api/scans");
  const sel = $("recent");
  sel.innerHTML = "<option value=''>—</option>";
  for (const s of r.scans) {
    const o = document.createElement("option");
    o.value = s.id;
    o.textContent = s.name + " (" + s.stage + ")";
    if (s.id === state.scan) o.selected = true;
    sel.append(o);
  }
}

// ---- profiles and materials
async function loadProfileNames() {
  const r = await api("GET", "/api/profiles");
  const sel = $("profile");
  sel.innerHTML = "";
  for (const p of r.profiles) {
    const o = document.createElement("option");
    o.value = o.textContent = p.name;
    sel.append(o);
  }
  return r.profiles;
}

async function loadMaterials(profile, material) {
  try {
    const p = await api("GET", "/api/profiles/" + encodeURIComponent(profile || $("profile").value));
    state.workArea = p.work_area_mm;
    const sel = $("material");
    sel.innerHTML = "";
    for (const name of Object.keys(p.materials)) {
      const o = document.createElement("option");
      o.value = o.textContent = name;
      sel.append(o);
    }
    if (material) sel.value = material;
  } catch (e) {
    say(e.message, true);
  }
}
$("profile").addEventListener("change", () => loadMaterials());

async function loadProfiles() {
  const list = await loadProfileNames();
  const ul = $("profiles");
  ul.innerHTML = "";
  for (const p of list) {
    const li = document.createElement("li");
    const b = document.createElement("button");
    b.textContent = p.name + (p.valid ? "" : " (INVALID)");
    b.onclick = () => showProfile(p.name);
    li.append(b, " ", p.path);
    ul.append(li);
  }
}

async function showProfile(name) {
  state.profile = name;
  $("profile-title").textContent = name;
  try {
    const p = await api("GET", "/api/profiles/" + encodeURIComponent(name));
    $("profile-toml").textContent = "# " + p.path + "\n" + p.toml;
  } catch (e) {
    $("profile-toml").textContent = e.message;
  }
}

$("set").onclick = async () => {
  if (!state.profile) return;
  const body = {};
  body[$("set-key").value] = $("set-value").value;
  try {
    const r = await api("PUT", "/api/profiles/" + encodeURIComponent(state.profile), body);
    $("profile-result").textContent =
      r.path + ": " + r.changes.map((c) => c.key + " = " + c.new + " (was " + (c.old || "unset") + ")").join(", ");
    $("profile-result").className = "";
    showProfile(state.profile);
  } catch (e) {
    $("profile-result").textContent = e.message;
    $("profile-result").className = "bad";
  }
};

// ---- calibration grid (technician)
async function loadCalibrationChoices() {
  const r = await api("GET", "/api/profiles");
  const sel = $("cal-profile");
  const keep = sel.value || $("profile").value;
  sel.innerHTML = "";
  for (const p of r.profiles) {
    const o = document.createElement("option");
    o.value = o.textContent = p.name;
    sel.append(o);
  }
  if (keep) sel.value = keep;
  await loadCalibrationMaterials();
  $("cal-port").innerHTML = $("port").innerHTML;
  $("cal-port").value = "mock";
}

async function loadCalibrationMaterials() {
  try {
    const p = await api("GET", "/api/profiles/" + encodeURIComponent($("cal-profile").value));
    const sel = $("cal-material"), keep = sel.value;
    sel.innerHTML = "";
    for (const name of Object.keys(p.materials)) {
      const o = document.createElement("option");
      o.value = o.textContent = name;
      sel.append(o);
    }
    if (keep && p.materials[keep]) sel.value = keep;
  } catch (e) {
    $("cal-result").textContent = e.message;
    $("cal-result").className = "bad";
  }
}
$("cal-profile").addEventListener("change", loadCalibrationMaterials);

async function buildCalibration(stream) {
  const port = $("cal-port").value;
  if (stream && port !== "mock" &&
      !confirm("Stream the calibration grid to " + port + " on " + $("cal-material").value + "? The laser fires.")) return;
  const body = {
    profile: $("cal-profile").value,
    material: $("cal-material").value,
    mode: $("cal-mode").value,
    power: $("cal-power").value,
    speed: $("cal-speed").value,
    cell: $("cal-cell").value,
  };
  if (stream) body.port = port;
  $("cal-table").innerHTML = "";
  try {
    const c = await api("POST", "/api/calibration", body);
    $("cal-result").className = "";
    $("cal-result").textContent =
      c.cells + " cells (" + c.power_pct.length + " powers × " + c.speed_mm_min.length + " speeds) for " + c.profile +
      " / " + c.material + ", " + c.lines + " lines, about " + duration(c.est_seconds) + (c.job ? "; streaming (job " + c.job + ")…" : "");
    $("cal-svg").hidden = false;
    $("cal-svg").src = "/api/calibration/" + c.id + "/grid.svg";
    if (c.job) followCalibration(c.id, c.job);
  } catch (e) {
    $("cal-result").textContent = e.message;
    $("cal-result").className = "bad";
  }
}
$("cal-build").onclick = () => buildCalibration(false);
$("cal-stream").onclick = () => buildCalibration(true);

function followCalibration(id, job) {
  $("cal-bar").hidden = false;
  const es = new EventSource("/api/jobs/" + job + "/events");
  const show = (e) => {
    const ev = JSON.parse(e.data);
    $("cal-bar-fill").style.width = ev.percent + "%";
    $("cal-percent").textContent = ev.percent.toFixed(0) + "% · " + ev.state;
    return ev;
  };
  es.addEventListener("progress", show);
  es.addEventListener("end", async (e) => {
    const ev = show(e);
    es.close();
    const c = await api("GET", "/api/calibration/" + id);
    $("cal-result").textContent += " " + (ev.outcome || "ended") + (ev.reason ? ": " + ev.reason : "");
    if (c.table) showCalibrationTable(c.table);
  });
}

// Energy per mm in each cell on the simulated engraver; the cells that cut through are marked.
function showCalibrationTable(t) {
  const table = $("cal-table");
  table.innerHTML = "";
  const cap = document.createElement("caption");
  cap.textContent = "J/mm on the simulated engraver (" + t.model.laser_watts + " W, " + t.model.thickness_mm +
    " mm: " + t.model.cut_through_j_per_mm.toFixed(2) + " J/mm cuts through; * = cut through)";
  table.append(cap);
  const head = document.createElement("tr");
  head.innerHTML = "<th>mm/min \\ %</th>";
  for (const p of t.power_pct) {
    const th = document.createElement("th");
    th.textContent = p;
    head.append(th);
  }
  table.append(head);
  t.speed_mm_min.forEach((s, r) => {
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    th.textContent = s;
    tr.append(th);
    t.power_pct.forEach((_, c) => {
      const cell = t.cells[r * t.power_pct.length + c];
      const td = document.createElement("td");
      td.textContent = cell.energy_j_per_mm.toFixed(2) + (cell.cut_through ? " *" : "");
      if (cell.cut_through) td.className = "through";
      td.title = cell.moves + " moves, " + cell.burned_mm.toFixed(0) + " mm burned";
      tr.append(td);
    });
    table.append(tr);
  });
}

// ---- machine and job
async function loadPorts() {
  const r = await api("GET", "/api/ports");
  const sel = $("port");
  sel.innerHTML = "";
  for (const p of r.ports) {
    const o = document.createElement("option");
    o.value = p.port;
    o.textContent = p.port + " — " + p.kind;
    sel.append(o);
  }
  if (r.default) sel.value = r.default;
}
$("refresh-ports").onclick = loadPorts;

// Connect: the machine's firmware and state, and every setting that differs from the profile
// (POST /api/machine, what `edgelit profile read` reports; nothing moves, the laser stays off).
$("connect").onclick = async () => {
  const info = $("machine-info");
  info.textContent = "reading " + $("port").value + "…";
  try {
    const m = await api("POST", "/api/machine", { port: $("port").value, profile: $("profile").value });
    const diffs = m.differences.map((c) => c.setting + " " + c.key + ": profile " + c.profile + ", machine " + (c.machine === null ? "not reported" : c.machine));
    info.textContent =
      (m.firmware || "firmware not recognised") + " " + (m.version || m.banner || "") + " · " + m.state + " · " +
      (diffs.length ? diffs.length + " difference" + (diffs.length === 1 ? "" : "s") + " from " + m.profile + ": " + diffs.join("; ")
        : "matches the profile " + m.profile);
  } catch (e) {
    info.textContent = e.message;
  }
};

$("start").onclick = () => {
  const g = state.report && state.report.gcode;
  $("confirm-text").textContent =
    "Burn " + state.report.source + " on " + $("material").value + " (" + $("profile").value + ") at " +
    $("port").value + "? About " + duration(g && g.est_seconds) + ". Check the material is in place and the lid closed.";
  $("confirm").showModal();
};
$("confirm-no").onclick = () => $("confirm").close();
$("confirm-yes").onclick = () => {
  $("confirm").close();
  startJob(null);
};
$("resume-journal").onclick = () => startJob(state.job);

async function startJob(resume) {
  try {
    const r = await api("POST", "/api/jobs", {
      scan: state.scan,
      port: $("port").value,
      profile: $("profile").value,
      material: $("material").value,
      resume: resume,
    });
    watchJob(r.id);
  } catch (e) {
    say(e.message, true);
  }
}

function watchJob(id) {
  state.job = id;
  $("job").hidden = false;
  $("resume-journal").hidden = true;
  $("job-outcome").textContent = "";
  clearBurn();
  if (state.events) state.events.close();
  const es = new EventSource("/api/jobs/" + id + "/events");
  state.events = es;
  const show = (e) => showJob(JSON.parse(e.data));
  es.addEventListener("progress", show);
  es.addEventListener("end", (e) => {
    show(e);
    es.close();
  });
}

function showJob(ev) {
  const pct = ev.percent.toFixed(0) + "%";
  $("bar-fill").style.width = ev.percent + "%";
  $("percent").textContent = pct;
  $("state").textContent = ev.state;
  $("lines").textContent = ev.lines_acked + "/" + ev.lines_total;
  $("left").textContent = duration(ev.seconds_left);
  drawTrack(ev.track);
  if (!ev.running) {
    const why = ev.reason ? ": " + ev.reason : "";
    $("job-outcome").textContent = (ev.outcome || "ended") + why;
    $("job-outcome").className = ev.outcome === "completed" ? "good" : "bad";
    $("resume-journal").hidden = ev.outcome === "completed" || ev.outcome === "refused";
  }
}

let last = null;
function clearBurn() {
  const c = $("burn"), g = c.getContext("2d");
  g.fillStyle = "#0c0e11";
  g.fillRect(0, 0, c.width, c.height);
  const k = Math.min(c.width / state.workArea[0], c.height / state.workArea[1]);
  g.strokeStyle = "#333";
  g.strokeRect(0.5, 0.5, state.workArea[0] * k - 1, state.workArea[1] * k - 1);
  last = null;
}

function drawTrack(points) {
  const c = $("burn"), g = c.getContext("2d");
  const k = Math.min(c.width / state.workArea[0], c.height / state.workArea[1]);
  const at = (p) => [p[0] * k, c.height - p[1] * k];
  for (const p of points) {
    if (last) {
      const [x0, y0] = at(last), [x1, y1] = at(p);
      g.strokeStyle = p[2] > 0 ? "#ffb347" : "rgba(120,160,255,0.25)";
      g.lineWidth = p[2] > 0 ? 1.5 : 0.5;
      g.beginPath();
      g.moveTo(x0, y0);
      g.lineTo(x1, y1);
      g.stroke();
    }
    last = p;
  }
}

for (const [id, action] of [["pause", "pause"], ["resume", "resume"], ["stop", "stop"]]) {
  $(id).onclick = async () => {
    if (state.job === null) return;
    try {
      await api("POST", "/api/jobs/" + state.job + "/" + action);
    } catch (e) {
      say(e.message, true);
    }
  };
}

// ---- start
(async () => {
  try {
    const cfg = await api("GET", "/api/config");
    await loadProfileNames();
    $("profile").value = cfg.profile;
    await loadMaterials(cfg.profile, cfg.material);
    await loadPorts();
    if (cfg.port) $("port").value = cfg.port;
    await refreshRecent();
    clearBurn();
  } catch (e) {
    say(e.message, true);
  }
})();
