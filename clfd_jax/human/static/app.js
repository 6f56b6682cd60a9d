// The teacher's page: draws the scene streamed by clfd_jax/human/teleop.py and sends back only
// control input (3 axes in [-1, 1]), a chosen start, or questionnaire answers.
"use strict";
const params = new URLSearchParams(location.search);
const token = params.get("token");
const wsUrl = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : "");
const $ = (id) => document.getElementById(id);
// Exposed for tests and for curious teachers in the console.
const clfd = window.clfd = { scene: null, prompt: null, frame: null, frames: 0, fps: 0, outcomes: [], errors: [], connected: false, axes: [0, 0, 0], runFrameTimes: [] };
// Steps per second received during the last attempt (what the teacher was shown).
clfd.shownRate = () => { const t = clfd.runFrameTimes; return t.length > 1 ? 1000 * (t.length - 1) / (t[t.length - 1] - t[0]) : 0; };

let ws = null;
let chosen = null, selected = "cube";
// Where each body begins in a start vector (the scene's start_parts: {hand} or {cube, hand}).
const parts = () => (clfd.scene ? clfd.scene.start_parts : { hand: 0 });
const hasCube = () => "cube" in parts();
const keys = new Set();
const frameTimes = [];

function connect() {
  ws = new WebSocket(wsUrl);
  ws.onopen = () => { clfd.connected = true; status("Connected."); };
  ws.onclose = () => { clfd.connected = false; status("Disconnected: reconnecting..."); setTimeout(connect, 1000); };
  ws.onmessage = (ev) => handle(JSON.parse(ev.data));
}

function send(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }
function status(text, cls) { const s = $("status"); s.textContent = text; s.className = cls || ""; }

function handle(m) {
  if (m.type === "scene") { clfd.scene = m; $("task").textContent = m.task; draw(); return; }
  if (m.type === "error") { clfd.errors.push(m.message); $("error").textContent = m.message; return; }
  if (m.type === "prompt") { prompt(m); return; }
  if (m.type === "frame") {
    clfd.frame = m; clfd.frames += 1;
    const now = performance.now(); frameTimes.push(now);
    while (frameTimes.length && now - frameTimes[0] > 1000) frameTimes.shift();
    if (m.phase === "ready") clfd.runFrameTimes = [];
    if (m.phase === "run") { clfd.fps = frameTimes.length; clfd.runFrameTimes.push(now); }
    $("rate").textContent = `${clfd.fps} steps/s`;
    $("counts").textContent = `attempt ${m.attempt}, failed ${m.failed}`;
    if (m.phase === "ready") status("Ready: move to start the attempt.");
    else status(`Step ${m.t} / ${clfd.scene ? clfd.scene.horizon : "?"}`);
    draw(); return;
  }
  if (m.type === "outcome") {
    clfd.outcomes.push(m);
    const text = { success: "Success!", touch: "Touched an obstacle: try again from the same start.",
                   timeout: "Out of time: try again from the same start.", disconnected: "Connection lost: attempt discarded." }[m.outcome];
    status(text, m.outcome === "success" ? "success" : "fail");
    $("counts").textContent = `attempt ${m.attempt}, failed ${m.failed}, ${m.elapsed_s} s`;
  }
}

function prompt(m) {
  clfd.prompt = m; $("error").textContent = ""; $("label").textContent = m.label || "";
  const form = $("form"); form.hidden = true; form.innerHTML = "";
  if (m.mode === "message") status(m.text);
  if (m.mode === "demo") { chosen = null; clfd.frame = null; status("Demonstrate from the marked start: the scene resets there."); }
  if (m.mode === "choose") {
    chosen = m.default.slice(); selected = hasCube() ? "cube" : "hand";
    status("Choose the start, then press Enter.");
  }
  if (m.mode === "form") showForm(m.form);
  draw();
}

function showForm(f) {
  const form = $("form"); form.hidden = false;
  const h = document.createElement("h3"); h.textContent = f.title || "Questionnaire"; form.appendChild(h);
  for (const q of f.questions) {
    const label = document.createElement("label"); label.textContent = q.text; label.htmlFor = `q_${q.id}`; form.appendChild(label);
    let input;
    if (q.kind === "text") { input = document.createElement("textarea"); }
    else if (q.kind === "scale") {
      input = document.createElement("input"); input.type = "range"; input.min = q.range[0]; input.max = q.range[1]; input.step = 1;
      input.value = Math.round((q.range[0] + q.range[1]) / 2);
      const ends = document.createElement("div"); ends.className = "ends";
      ends.innerHTML = `<span></span><span></span>`; ends.children[0].textContent = q.low || ""; ends.children[1].textContent = q.high || "";
      form.appendChild(input); form.appendChild(ends); input.id = `q_${q.id}`; input.dataset.kind = "scale"; continue;
    } else {
      input = document.createElement("select");
      for (const o of q.options) { const opt = document.createElement("option"); opt.value = o; opt.textContent = o; input.appendChild(opt); }
    }
    input.id = `q_${q.id}`; input.dataset.kind = q.kind; form.appendChild(input);
  }
  const b = document.createElement("button"); b.type = "submit"; b.textContent = "Submit"; b.id = "submit"; form.appendChild(b);
  form.onsubmit = (ev) => {
    ev.preventDefault();
    const answers = {};
    for (const q of f.questions) {
      const el = $(`q_${q.id}`);
      answers[q.id] = q.kind === "scale" ? parseInt(el.value, 10) : el.value;
    }
    send({ type: "answers", form: f.id, answers });
  };
  status(f.title || "Please answer:");
}

// ---------------------------------------------------------------- input
const typing = () => document.activeElement && ["TEXTAREA", "INPUT", "SELECT"].includes(document.activeElement.tagName);
window.addEventListener("keydown", (e) => {
  if (typing()) return;
  keys.add(e.code);
  if (clfd.prompt && clfd.prompt.mode === "choose") {
    if (e.code === "Tab") { e.preventDefault(); toggleSelected(); }
    if (e.code === "Enter") confirmStart();
  }
  if (e.code.startsWith("Arrow") || e.code === "Tab") e.preventDefault();
});
window.addEventListener("keyup", (e) => keys.delete(e.code));
window.addEventListener("blur", () => keys.clear());  // a key released outside the page must not stick

function keyboardAxes() {
  const k = (...codes) => codes.some((c) => keys.has(c)) ? 1 : 0;
  const speed = keys.has("ShiftLeft") || keys.has("ShiftRight") ? 1.0 : 0.6;
  // Top view: x (far side) is up on the screen, y is to the left.
  return [k("ArrowUp", "KeyW") - k("ArrowDown", "KeyS"), k("ArrowLeft", "KeyA") - k("ArrowRight", "KeyD"), k("KeyR", "PageUp") - k("KeyF", "PageDown")].map((v) => v * speed);
}

let padButtons = [];
function gamepadAxes() {
  const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()).filter(Boolean) : [];
  if (!pads.length) return null;
  const p = pads[0], dz = (v) => (Math.abs(v) < 0.15 ? 0 : v);
  const a = (i) => dz(p.axes[i] || 0);
  const pressed = p.buttons.map((b) => b.pressed);
  if (clfd.prompt && clfd.prompt.mode === "choose") {
    if (pressed[0] && !padButtons[0]) confirmStart();
    if (pressed[2] && !padButtons[2]) toggleSelected();
  }
  padButtons = pressed;
  return [-a(1), -a(0), -a(3)];
}

function currentAxes() {
  const kb = keyboardAxes(), gp = gamepadAxes();
  const axes = gp ? kb.map((v, i) => (v !== 0 ? v : gp[i])) : kb;
  return axes.map((v) => Math.max(-1, Math.min(1, v)));
}

function toggleSelected() { if (hasCube()) selected = selected === "cube" ? "hand" : "cube"; draw(); }
function confirmStart() { if (chosen) send({ type: "choose", start: chosen }); }

const CHOOSE_SPEED = 0.004;  // m per tick while choosing a start
setInterval(() => {
  const axes = currentAxes(); clfd.axes = axes;
  if (clfd.prompt && clfd.prompt.mode === "choose" && chosen && clfd.scene) {
    const o = parts()[selected];
    const lim = clfd.scene.start_area_half;
    chosen[o] = Math.max(-lim, Math.min(lim, chosen[o] + CHOOSE_SPEED * axes[0]));
    chosen[o + 1] = Math.max(-lim, Math.min(lim, chosen[o + 1] + CHOOSE_SPEED * axes[1]));
    if (selected !== "cube")  // the cube rests on the table
      chosen[o + 2] = Math.max(clfd.scene.ee_low[2], Math.min(clfd.scene.ee_high[2], chosen[o + 2] + CHOOSE_SPEED * axes[2]));
    draw();
  } else {
    send({ type: "control", axes });
  }
}, 20);

// ---------------------------------------------------------------- drawing
function draw() {
  const sc = clfd.scene; if (!sc) return;
  const top = $("top").getContext("2d"), side = $("side").getContext("2d");
  const W = 480, S = W / 0.8;  // 0.8 m across
  // top: screen (u, v) = (centre - y * S, centre - x * S); side: (u, v) = (centre - x * S, bottom - z * S)
  const T = (x, y) => [W / 2 - y * S, W / 2 - x * S];
  const Sd = (x, z) => [W / 2 - x * S, 230 - z * S];
  top.clearRect(0, 0, W, W); side.clearRect(0, 0, W, 240);
  const a = sc.start_area_half;
  top.strokeStyle = "#ddd"; top.strokeRect(...T(a, a), 2 * a * S, 2 * a * S);
  side.strokeStyle = "#888"; side.beginPath(); side.moveTo(0, 230); side.lineTo(W, 230); side.stroke();
  for (const o of sc.obstacles) {
    top.fillStyle = "#e53935"; side.fillStyle = "#e53935";
    top.fillRect(...T(o.center[0] + o.half[0], o.center[1] + o.half[1]), 2 * o.half[1] * S, 2 * o.half[0] * S);
    side.fillRect(...Sd(o.center[0] + o.half[0], o.center[2] + o.half[2]), 2 * o.half[0] * S, 2 * o.half[2] * S);
  }
  const circle = (ctx, [u, v], r, color, fill) => { ctx.beginPath(); ctx.arc(u, v, r, 0, 2 * Math.PI); if (fill) { ctx.fillStyle = color; ctx.fill(); } else { ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.stroke(); } };
  circle(top, T(sc.goal[0], sc.goal[1]), sc.success_radius * S, "#43a047", false);
  circle(side, Sd(sc.goal[0], sc.goal[2]), sc.success_radius * S, "#43a047", false);
  const p = clfd.prompt;
  const start = p && p.mode === "demo" ? p.start : (p && p.mode === "choose" ? chosen : null);
  if (start) {  // the queried (or chosen) start: a ring at the moving object, a cross at the hand
    circle(top, T(start[0], start[1]), 14, "#d81b60", false);
    circle(side, Sd(start[0], start[2]), 14, "#d81b60", false);
    if (parts().hand > 0) {
      const [u, v] = T(start[parts().hand], start[parts().hand + 1]); top.strokeStyle = "#d81b60"; top.beginPath(); top.moveTo(u - 8, v - 8); top.lineTo(u + 8, v + 8); top.moveTo(u + 8, v - 8); top.lineTo(u - 8, v + 8); top.stroke();
    }
  }
  let ee = null, cube = null;
  if (p && p.mode === "choose" && chosen) { const at = parts(); ee = chosen.slice(at.hand, at.hand + 3); if (hasCube()) cube = chosen.slice(at.cube, at.cube + 3); }
  else if (clfd.frame) { ee = clfd.frame.ee; cube = clfd.frame.cube || null; }
  if (cube) {
    const h = sc.cube_half, yaw = clfd.frame && clfd.frame.quat && !(p && p.mode === "choose") ? 2 * Math.atan2(clfd.frame.quat[3], clfd.frame.quat[0]) : 0;
    const [u, v] = T(cube[0], cube[1]);
    top.save(); top.translate(u, v); top.rotate(-yaw); top.fillStyle = selected === "cube" && p && p.mode === "choose" ? "#1e88e5" : "#64b5f6"; top.fillRect(-h * S, -h * S, 2 * h * S, 2 * h * S); top.restore();
    side.fillStyle = "#64b5f6"; side.fillRect(...Sd(cube[0] + h, cube[2] + h), 2 * h * S, 2 * h * S);
  }
  if (ee) {
    top.fillStyle = "rgba(66,66,66,0.8)"; side.fillStyle = "rgba(66,66,66,0.8)";
    for (let i = 0; i < sc.hand_offsets.length; i++) {
      const c = sc.hand_offsets[i], h = sc.hand_halves[i];
      top.fillRect(...T(ee[0] + c[0] + h[0], ee[1] + c[1] + h[1]), 2 * h[1] * S, 2 * h[0] * S);
      side.fillRect(...Sd(ee[0] + c[0] + h[0], ee[2] + c[2] + h[2]), 2 * h[0] * S, 2 * h[2] * S);
    }
  }
}

connect();
