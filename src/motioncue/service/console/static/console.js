// motioncue console: the page's logic (no library, no network but this server).
"use strict";

const $ = (id) => document.getElementById(id);
const state = {
  init: null, frame: null, history: [], paused: false, windowS: 10, view: { az: -0.6, el: 0.45 },
  draws: 0, frames: 0, fps: 0, fpsT0: performance.now(), fpsN: 0, dirty: false, lastTraceDraw: 0,
};
window.consoleStats = state;            // read by the tests (frames received, view redraws, fps)

// ------------------------------------------------------------------ websocket
function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { $("conn").textContent = "live"; };
  ws.onclose = () => { $("conn").textContent = "disconnected: retrying"; setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "init") onInit(m);
    else if (m.type === "frame") onFrame(m);
    else if (m.type === "error") $("conn").textContent = m.error;
  };
  state.ws = ws;
}

function onInit(m) {
  state.init = m;
  state.history = m.history.slice();
  $("platform").textContent = `platform ${m.platform}`;
  $("trace-note").textContent = `aircraft vs platform (${m.platform_signal}); ${m.axes}`;
  rigList(m.rigs, m.rig);
  buildTraces();
  loadWashout();
}

function onFrame(f) {
  state.frame = f;
  state.frames += 1;
  if (f.trace) {
    state.history.push(f.trace);
    const keep = (state.init ? state.init.window_s : 30) + 1;
    while (state.history.length && f.t_wall - state.history[0].t > keep) state.history.shift();
  }
  const now = performance.now();
  if (!(now - state.lastPanels < 250)) {        // the tables 4 times a second: each rebuild costs a layout
    state.lastPanels = now;
    rigList(f.rigs, f.rig);
    showMode(f);
    showHealth(f);
    showStats(f);
  } else if (!state.lastMode || state.lastMode !== f.mode) showMode(f);
  state.lastMode = f.mode;
  drawView();
  showLegs();
}

function rigList(rigs, current) {
  const sel = $("rig");
  const names = (rigs || []).map((r) => r.rig);
  if (!names.includes(current)) names.unshift(current);
  const want = names.join(",");
  if (sel.dataset.names !== want) {
    sel.innerHTML = "";
    for (const n of names) {
      const r = (rigs || []).find((x) => x.rig === n);
      const o = document.createElement("option");
      o.value = n;
      o.textContent = r ? `${n} (${r.stages.length} stages)` : n;
      sel.appendChild(o);
    }
    sel.dataset.names = want;
  }
  if (document.activeElement !== sel) sel.value = current;
}
$("rig").addEventListener("change", (e) => state.ws.send(JSON.stringify({ select_rig: e.target.value })));

// ------------------------------------------------------------------ status panels
function showMode(f) {
  const el = $("mode");
  const mode = f.mode || "none";
  el.className = `mode ${mode}`;
  el.textContent = f.mode ? (f.measurement_lost ? "ESTOP (0 V: measurements lost)" : f.mode) : "no controller";
}

const fmt = (x, d = 1) => (x === null || x === undefined ? "–" : Number(x).toFixed(d));

function showHealth(f) {
  const rows = Object.entries(f.health).map(([s, h]) =>
    `<tr><td>${s}</td><td class="${h.alive ? "alive" : "dead"}">${h.alive ? "● alive" : "○ gone"}</td>` +
    `<td class="num">${h.rate_hz === null ? "–" : fmt(h.rate_hz, 0) + " Hz"}</td><td class="dim">${h.key}</td></tr>`);
  $("health").tBodies[0].innerHTML = rows.join("");
}

function esc(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
}

function showStats(f) {
  const c = f.clamp;
  const counts = Object.entries(c.counts).map(([k, n]) => `${k} ${n}`).join(", ") || "none";
  const rows = [
    ["measurement age", f.measurement_age_ms === null ? "no measurement" : `${fmt(f.measurement_age_ms, 1)} ms`],
    ["last leg command", f.command_age_ms === null ? "none yet" : `${fmt(f.command_age_ms, 0)} ms ago`],
    ["clamp events", `${c.events} of ${c.samples} targets` +
      (c.since_last_s === null ? "" : ` (last ${fmt(c.since_last_s, 1)} s ago: ${c.last_limits.join(", ")})`)],
    ["limit counters", counts],
    ["forward kinematics", f.fk_failures ? `${f.fk_failures} failures` : "ok"],
  ];
  const ctl = f.controller_status;
  if (ctl) rows.push(["control periods", `${ctl.periods} run, ${ctl.missed} missed in ${ctl.overruns} overruns`]);
  const src = f.source_status;
  if (src) {
    const items = Object.entries(src).filter(([k]) => k !== "received_s")
      .map(([k, v]) => `${k}: ${typeof v === "object" ? JSON.stringify(v) : v}`);
    rows.push(["source", items.join("; ")]);
  }
  const wo = f.washout_status;
  if (wo) rows.push(["washout", wo.ok ? `retuned (${wo.retunes ?? "?"}) from ${wo.source}` : `refused: ${wo.error}`]);
  $("stats").tBodies[0].innerHTML = rows.map(([k, v]) => `<tr><th>${k}</th><td>${esc(v)}</td></tr>`).join("");
}

// ------------------------------------------------------------------ the 3D view
function project(p, W, H, scale) {
  const { az, el } = state.view;
  const ca = Math.cos(az), sa = Math.sin(az), ce = Math.cos(el), se = Math.sin(el);
  const x = ca * p[0] - sa * p[1], y = sa * p[0] + ca * p[1];        // turn about z
  const depth = y * ce + p[2] * se, up = p[2] * ce - y * se;         // tilt
  const d = 4.0, k = scale * d / (d + depth);
  return [Math.round(W / 2 + k * x), Math.round(H * 0.68 - k * up)];
}

function ring(points) {          // joints in order around the z axis
  return points.map((p, i) => [Math.atan2(p[1], p[0]), i]).sort((a, b) => a[0] - b[0]).map((x) => x[1]);
}

function legColour(use) {
  const m = state.init.stroke_margin_m / (state.init.leg_max_length_m - state.init.leg_min_length_m);
  const d = Math.min(use, 1 - use);                   // distance to the nearer end, as a fraction of the stroke
  const t = Math.max(0, Math.min(1, (d - m) / (0.25 - m)));
  return `hsl(${Math.round(120 * t)}, 85%, 52%)`;
}

function polygon(ctx, pts, order) {
  ctx.beginPath();
  order.forEach((i, n) => (n ? ctx.lineTo(...pts[i]) : ctx.moveTo(...pts[i])));
  ctx.closePath();
}

function drawView() {
  const cv = $("view"), ctx = cv.getContext("2d"), W = cv.width, H = cv.height;
  const f = state.frame, ini = state.init;
  ctx.clearRect(0, 0, W, H);
  if (!ini) return;
  const base = ini.base_joints_m;
  const R = Math.max(...base.map((p) => Math.hypot(p[0], p[1])));
  const scale = 0.36 * W / R;
  const P = (p) => project(p, W, H, scale);
  ctx.lineWidth = 1;
  ctx.strokeStyle = "#252c35";                         // floor grid
  for (let i = -4; i <= 4; i++) {
    const a = P([i * R / 3, -4 * R / 3, 0]), b = P([i * R / 3, 4 * R / 3, 0]);
    const c = P([-4 * R / 3, i * R / 3, 0]), d = P([4 * R / 3, i * R / 3, 0]);
    ctx.beginPath(); ctx.moveTo(...a); ctx.lineTo(...b); ctx.moveTo(...c); ctx.lineTo(...d); ctx.stroke();
  }
  const bp = base.map(P);
  ctx.fillStyle = "#3a4350"; ctx.strokeStyle = "#6e7781"; ctx.lineWidth = 2;
  polygon(ctx, bp, ring(base)); ctx.fill(); ctx.stroke();
  arrow(ctx, P([0, 0, 0]), P([0.5 * R, 0, 0]), "#8a93a0", "x fwd");
  if (f && f.ghost) drawPlatform(ctx, f.ghost, bp, P, true);
  if (f && f.measured) drawPlatform(ctx, f.measured, bp, P, false);
  state.draws += 1;
}

function arrow(ctx, a, b, colour, label) {
  ctx.strokeStyle = colour; ctx.fillStyle = colour; ctx.lineWidth = 1.5;
  ctx.beginPath(); ctx.moveTo(...a); ctx.lineTo(...b); ctx.stroke();
  ctx.font = "11px sans-serif"; ctx.fillText(label, b[0] + 4, b[1]);
}

function drawPlatform(ctx, v, bp, P, ghost) {
  const pj = v.platform_joints_m.map(P);
  const order = ring(v.platform_joints_m.map((p, i) => [p[0] - v.pose[0], p[1] - v.pose[1]]));
  ctx.save();
  if (ghost) { ctx.setLineDash([6, 5]); ctx.globalAlpha = 0.55; }
  for (let i = 0; i < 6; i++) {                       // legs
    ctx.strokeStyle = ghost ? "#c9d1d9" : legColour(v.stroke_use[i]);
    ctx.lineWidth = ghost ? 1.5 : 5;
    ctx.beginPath(); ctx.moveTo(...bp[i]); ctx.lineTo(...pj[i]); ctx.stroke();
  }
  polygon(ctx, pj, order);
  if (!ghost) { ctx.fillStyle = "rgba(88,166,255,0.35)"; ctx.fill(); }
  ctx.strokeStyle = ghost ? "#c9d1d9" : "#58a6ff"; ctx.lineWidth = 2; ctx.stroke();
  ctx.restore();
}

function showLegs() {
  const f = state.frame;
  if (!f || !f.measured || !state.init) { $("legs").textContent = ""; return; }
  $("legs").innerHTML = f.measured.stroke_use.map((u, i) =>
    `<span style="background:${legColour(u)}">leg ${i + 1} ${(100 * u).toFixed(0)} %</span>`).join("") +
    `<span class="dim" style="color:#8a93a0">stroke used</span>`;
}

// drag to turn the view
(() => {
  let drag = null;
  const cv = $("view");
  cv.addEventListener("mousedown", (e) => { drag = [e.clientX, e.clientY, state.view.az, state.view.el]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", (e) => {
    if (!drag) return;
    state.view.az = drag[2] - (e.clientX - drag[0]) * 0.01;
    state.view.el = Math.max(-0.2, Math.min(1.4, drag[3] + (e.clientY - drag[1]) * 0.01));
    state.dirty = true;
  });
})();

// ------------------------------------------------------------------ traces
const TRACES = [
  ["f_x", "specific force x (m/s²)", "ac_f", "pf_f", 0], ["f_y", "specific force y (m/s²)", "ac_f", "pf_f", 1],
  ["f_z", "specific force z − 1 g (m/s²)", "ac_f", "pf_f", 2], ["p", "roll rate p (rad/s)", "ac_w", "pf_w", 0],
  ["q", "pitch rate q (rad/s)", "ac_w", "pf_w", 1], ["r", "yaw rate r (rad/s)", "ac_w", "pf_w", 2],
];
const LEG_COLOURS = ["#58a6ff", "#3fb950", "#d29922", "#f85149", "#bc8cff", "#39c5cf"];

function buildTraces() {
  const box = $("traces");
  if (box.childElementCount) return;
  for (const [id] of TRACES) box.insertAdjacentHTML("beforeend", `<div class="trace"><canvas id="tr-${id}"></canvas></div>`);
  box.insertAdjacentHTML("beforeend", '<div class="trace wide"><canvas id="tr-v"></canvas></div>');
  for (const cv of box.querySelectorAll("canvas")) {
    cv.addEventListener("wheel", (e) => {
      e.preventDefault();
      const w = state.windowS * (e.deltaY > 0 ? 1.25 : 0.8);
      state.windowS = Math.max(1, Math.min(state.init ? state.init.window_s : 30, w));
      $("window").value = "";
      drawTraces(true);
    }, { passive: false });
  }
}

function plot(cv, title, series, t1) {
  const r = cv.getBoundingClientRect();
  if (cv.width !== Math.round(r.width)) { cv.width = Math.round(r.width); cv.height = Math.round(r.height); }
  const ctx = cv.getContext("2d"), W = cv.width, H = cv.height, t0 = t1 - state.windowS;
  ctx.clearRect(0, 0, W, H);
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (const [t, y] of s.pts) if (t >= t0 && y !== null) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
  if (!isFinite(lo)) { lo = -1; hi = 1; }
  const pad = Math.max(0.05 * (hi - lo), 1e-3); lo -= pad; hi += pad;
  const X = (t) => 40 + (W - 46) * (t - t0) / state.windowS, Y = (y) => 16 + (H - 30) * (hi - y) / (hi - lo);
  ctx.strokeStyle = "#2c333d"; ctx.beginPath(); ctx.moveTo(40, Y(0)); ctx.lineTo(W - 6, Y(0)); ctx.stroke();
  for (const s of series) {
    ctx.strokeStyle = s.colour; ctx.lineWidth = 1.4; ctx.setLineDash(s.dash || []); ctx.beginPath();
    let pen = false;
    for (const [t, y] of s.pts) {
      if (t < t0 || y === null) { pen = false; continue; }
      pen ? ctx.lineTo(X(t), Y(y)) : ctx.moveTo(X(t), Y(y));
      pen = true;
    }
    ctx.stroke();
  }
  ctx.setLineDash([]); ctx.fillStyle = "#8a93a0"; ctx.font = "11px sans-serif";
  ctx.fillText(title, 44, 11);
  ctx.fillText(hi.toPrecision(3), 2, 22); ctx.fillText(lo.toPrecision(3), 2, H - 14);
  ctx.fillText(`-${state.windowS.toFixed(state.windowS < 10 ? 1 : 0)} s`, 40, H - 2);
}

function drawTraces(force) {
  if (!state.init || (state.paused && !force)) return;
  const h = state.history;
  const t1 = state.paused && state.pausedAt ? state.pausedAt : (h.length ? h[h.length - 1].t : 0);
  const col = (k, i) => h.map((p) => [p.t, p[k] ? p[k][i] : null]);
  for (const [id, title, ac, pf, i] of TRACES) {
    plot($(`tr-${id}`), title, [{ pts: col(ac, i), colour: "#58a6ff" }, { pts: col(pf, i), colour: "#f0883e" }], t1);
  }
  plot($("tr-v"), "leg voltages (V), legs 1-6", LEG_COLOURS.map((c, i) => ({ pts: col("v", i), colour: c })), t1);
}

$("pause").addEventListener("click", () => {
  state.paused = !state.paused;
  state.pausedAt = state.history.length ? state.history[state.history.length - 1].t : 0;
  $("pause").textContent = state.paused ? "resume" : "pause";
  drawTraces(true);
});
$("window").addEventListener("change", (e) => { state.windowS = Number(e.target.value) || 10; drawTraces(true); });

// ------------------------------------------------------------------ animation
function tick(now) {
  if (state.dirty) { state.dirty = false; drawView(); }
  if (now - state.fpsT0 >= 1000) {
    state.fps = (1000 * (state.draws - state.fpsN)) / (now - state.fpsT0);
    state.fpsT0 = now; state.fpsN = state.draws;
    $("view-info").textContent = `${state.fps.toFixed(0)} frames/s; ghost (dashed): the commanded pose; ` +
      "legs coloured by stroke use (green mid-stroke, red at an end)";
  }
  if (now - state.lastTraceDraw > 100) { state.lastTraceDraw = now; drawTraces(false); }
  requestAnimationFrame(tick);
}

// ------------------------------------------------------------------ operator
async function api(path, body) {
  const r = await fetch(path, { method: body === undefined ? "GET" : "POST", credentials: "same-origin",
    headers: { "Content-Type": "application/json" }, body: body === undefined ? undefined : JSON.stringify(body) });
  let data = {};
  try { data = await r.json(); } catch (e) { data = { error: `HTTP ${r.status}` }; }
  return [r.status, data];
}

function showUser(user) {
  $("who").textContent = user ? `operator ${user}` : "not logged in";
  $("logout").hidden = !user;
  $("login").hidden = !!user;
}

$("login").addEventListener("submit", async (e) => {
  e.preventDefault();
  const [st, d] = await api("/api/login", { user: $("user").value, password: $("password").value });
  $("password").value = "";
  const m = $("login-msg");
  if (st === 200) { m.className = "msg ok"; m.textContent = `logged in as ${d.user}`; showUser(d.user); }
  else { m.className = "msg bad"; m.textContent = d.error || `login refused (HTTP ${st})`; showUser(null); }
});
$("logout").addEventListener("click", async () => { await api("/api/logout", {}); showUser(null); });

async function estop(engage) {
  const a = $("ack");
  a.className = "msg wait";
  a.textContent = engage ? "e-stop sent: waiting for the controller's acknowledgement…" : "release sent: waiting…";
  const [st, d] = await api("/api/estop", { engage });
  if (st !== 200) { a.className = "msg bad"; a.textContent = `${engage ? "e-stop" : "release"} not sent: ${d.error}`; return; }
  a.className = d.acknowledged ? "msg ok" : "msg bad";
  a.textContent = d.message;
}
$("estop").addEventListener("click", () => estop(true));
$("release").addEventListener("click", () => estop(false));
document.addEventListener("keydown", (e) => {
  const tag = (e.target && e.target.tagName) || "";
  if (["INPUT", "SELECT", "TEXTAREA"].includes(tag) || e.ctrlKey || e.metaKey || e.altKey) return;
  if (e.code === "Space" || e.key === "e" || e.key === "E") { e.preventDefault(); estop(true); }
});

// ------------------------------------------------------------------ washout
async function loadWashout() {
  const [st, d] = await api("/api/washout");
  const msg = $("washout-msg");
  if (st !== 200 || !d.available) {
    msg.className = "msg bad";
    msg.textContent = `${d.error}: asking again in 3 s`;
    clearTimeout(state.washoutRetry);
    state.washoutRetry = setTimeout(loadWashout, 3000);
    return;
  }
  if (msg.className === "msg bad" && msg.textContent.includes("asking again")) { msg.className = "msg"; msg.textContent = ""; }
  $("washout-algo").textContent = `(${d.algorithm}; ${d.retunes ?? 0} live retunes so far)`;
  $("washout").tBodies[0].innerHTML = d.rows.map((r) =>
    `<tr><td>${esc(r.key)}</td><td>${r.editable ? `<input data-key="${esc(r.key)}" value="${esc(r.value_text)}" ` +
      `data-was="${esc(r.value_text)}">` : esc(r.value_text)}</td><td>${esc(r.unit)}</td><td>${esc(r.range)}</td>` +
    `<td>${esc(r.default_text)}</td><td class="desc">${esc(r.description)}</td></tr>`).join("");
  for (const inp of $("washout").querySelectorAll("input")) {
    inp.addEventListener("input", () => inp.classList.toggle("changed", inp.value !== inp.dataset.was));
    inp.addEventListener("keydown", (e) => { if (e.key === "Enter") applyWashout(inp); });
  }
}

async function applyWashout(inp) {
  const msg = $("washout-msg");
  msg.className = "msg wait";
  msg.textContent = `${inp.dataset.key} = ${inp.value}: sent on config/washout, waiting for the washout stage…`;
  const [st, d] = await api("/api/washout", { key: inp.dataset.key, value: inp.value });
  if (st === 200 && d.ok) {
    msg.className = "msg ok";
    msg.textContent = `${inp.dataset.key} = ${inp.value} applied (cross-fading in; retune ${d.retunes})`;
    loadWashout();
  } else {
    msg.className = "msg bad";
    msg.textContent = `${inp.dataset.key} = ${inp.value} refused: ${d.error}`;
  }
}
$("reload-washout").addEventListener("click", loadWashout);

api("/api/me").then(([, d]) => showUser(d.user));
connect();
requestAnimationFrame(tick);
