// mecanav console: draws the robot's live state on a canvas and sends the
// operator's commands. Plain JS, no build step. World frame: the map's (x
// right, y up, metres); the view maps it to screen pixels.
"use strict";

const state = {
  connected: false,
  hello: null,
  layers: {},        // name -> {width, height, resolution_m, origin, canvas, ctx}
  live: null,        // the latest live frame
  frames: 0,
  gridFrames: 0,
  errors: [],
};
window.consoleState = state;

const canvas = document.getElementById("view");
const ctx = canvas.getContext("2d");
const view = { scale: 40, cx: 0, cy: 0, fitted: false };
let mode = "pan";
let socket = null;

// ---------------------------------------------------------------- colours

function mapColour(v) {
  if (v < 0) return [205, 205, 205, 255];
  const g = Math.round(254 - Math.min(v, 100) * 2.54);
  return [g, g, g, 255];
}

function costColour(v) {
  if (v <= 0) return [0, 0, 0, 0];
  if (v >= 99) return [200, 0, 200, 160];
  const f = v / 100;
  return [Math.round(255 * f), Math.round(120 * (1 - f)), Math.round(255 * (1 - f)), 110];
}

function lookupTable(colour) {
  const lut = new Uint8ClampedArray(256 * 4);
  for (let b = 0; b < 256; b++) {
    const v = b > 127 ? b - 256 : b;
    lut.set(colour(v), b * 4);
  }
  return lut;
}
const LUTS = { map: lookupTable(mapColour), costmap: lookupTable(costColour) };
LUTS.local_costmap = LUTS.costmap;

// ---------------------------------------------------------------- grids

async function inflate(bytes) {
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

function applyGrid(header, cells) {
  let layer = state.layers[header.layer];
  if (header.full || !layer || layer.width !== header.width || layer.height !== header.height) {
    const off = document.createElement("canvas");
    off.width = header.width;
    off.height = header.height;
    layer = { canvas: off, ctx: off.getContext("2d") };
    state.layers[header.layer] = layer;
  }
  Object.assign(layer, {
    width: header.width, height: header.height,
    resolution_m: header.resolution_m, origin: header.origin,
  });
  const lut = LUTS[header.layer] || LUTS.map;
  let offset = 0;
  for (const t of header.tiles) {
    if (t.w === 0 || t.h === 0) continue;
    const image = layer.ctx.createImageData(t.w, t.h);
    const px = image.data;
    for (let r = 0; r < t.h; r++) {
      // Grid row 0 is the lowest y; canvas row 0 is the top.
      const src = offset + r * t.w;
      const dst = (t.h - 1 - r) * t.w * 4;
      for (let c = 0; c < t.w; c++) {
        const k = cells[src + c] * 4;
        const d = dst + c * 4;
        px[d] = lut[k]; px[d + 1] = lut[k + 1]; px[d + 2] = lut[k + 2]; px[d + 3] = lut[k + 3];
      }
    }
    layer.ctx.putImageData(image, t.x, header.height - t.y - t.h);
    offset += t.w * t.h;
  }
  state.gridFrames++;
  if (header.layer === "map" && header.full && !view.fitted) fitMap(layer);
  draw();
}

let binaryChain = Promise.resolve();
function onBinary(buffer) {
  // Grids are inflated asynchronously; chain them so tiles apply in order.
  binaryChain = binaryChain.then(async () => {
    const dv = new DataView(buffer);
    const n = dv.getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
    applyGrid(header, await inflate(new Uint8Array(buffer, 4 + n)));
  }).catch((err) => { state.errors.push(String(err)); notice("error", String(err)); });
}

// ---------------------------------------------------------------- view

function resize() {
  const r = canvas.getBoundingClientRect();
  canvas.width = Math.max(1, Math.round(r.width));
  canvas.height = Math.max(1, Math.round(r.height));
  draw();
}

function toScreen(x, y) {
  return [(x - view.cx) * view.scale + canvas.width / 2,
          canvas.height / 2 - (y - view.cy) * view.scale];
}

function toWorld(sx, sy) {
  return [(sx - canvas.width / 2) / view.scale + view.cx,
          (canvas.height / 2 - sy) / view.scale + view.cy];
}

// For tests and the devtools console: where a world point is drawn.
window.consoleView = { view, toScreen, toWorld };

function fitMap(layer) {
  const w = layer.width * layer.resolution_m, h = layer.height * layer.resolution_m;
  view.cx = layer.origin.x + w / 2;
  view.cy = layer.origin.y + h / 2;
  view.scale = Math.min(canvas.width / w, canvas.height / h) * 0.95;
  view.fitted = true;
}

function centerRobot() {
  const robot = state.live && state.live.robot;
  if (!robot) return;
  view.cx = robot.x; view.cy = robot.y;
  view.scale = Math.max(view.scale, 60);
  draw();
}

function drawLayer(layer) {
  const [sx, sy] = toScreen(layer.origin.x, layer.origin.y);
  const w = layer.width * layer.resolution_m * view.scale;
  const h = layer.height * layer.resolution_m * view.scale;
  ctx.save();
  ctx.translate(sx, sy);
  ctx.rotate(-(layer.origin.yaw || 0));
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(layer.canvas, 0, -h, w, h);
  ctx.restore();
}

function polyline(points, stride, colour, width) {
  if (!points || points.length < 2 * stride) return;
  ctx.strokeStyle = colour;
  ctx.lineWidth = width;
  ctx.beginPath();
  for (let i = 0; i < points.length; i += stride) {
    const [x, y] = toScreen(points[i], points[i + 1]);
    if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
  }
  ctx.stroke();
}

function arrow(x, y, yaw, length, colour, width) {
  const [sx, sy] = toScreen(x, y);
  const [ex, ey] = toScreen(x + length * Math.cos(yaw), y + length * Math.sin(yaw));
  ctx.strokeStyle = colour;
  ctx.lineWidth = width;
  ctx.beginPath();
  ctx.moveTo(sx, sy);
  ctx.lineTo(ex, ey);
  const a = Math.atan2(ey - sy, ex - sx), head = Math.max(5, width * 3);
  ctx.lineTo(ex - head * Math.cos(a - 0.4), ey - head * Math.sin(a - 0.4));
  ctx.moveTo(ex, ey);
  ctx.lineTo(ex - head * Math.cos(a + 0.4), ey - head * Math.sin(a + 0.4));
  ctx.stroke();
}

function drawRobot(robot) {
  const fp = (state.hello && state.hello.footprint) || { length_m: 0.4, width_m: 0.4 };
  const [sx, sy] = toScreen(robot.x, robot.y);
  ctx.save();
  ctx.translate(sx, sy);
  ctx.rotate(-robot.yaw);
  const l = fp.length_m * view.scale, w = fp.width_m * view.scale;
  ctx.fillStyle = "rgba(43, 108, 176, 0.35)";
  ctx.strokeStyle = "#2b6cb0";
  ctx.lineWidth = 2;
  ctx.fillRect(-l / 2, -w / 2, l, w);
  ctx.strokeRect(-l / 2, -w / 2, l, w);
  ctx.restore();
  arrow(robot.x, robot.y, robot.yaw, Math.max(fp.length_m * 0.8, 12 / view.scale), "#1a365d", 2);
}

const show = {
  costmap: document.getElementById("show-costmap"),
  particles: document.getElementById("show-particles"),
  scan: document.getElementById("show-scan"),
};

function draw() {
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.fillStyle = "#7f7f7f";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (state.layers.map) drawLayer(state.layers.map);
  if (show.costmap.checked) {
    if (state.layers.costmap) drawLayer(state.layers.costmap);
    if (state.layers.local_costmap) drawLayer(state.layers.local_costmap);
  }
  const live = state.live;
  if (live) {
    if (show.particles.checked && live.particles) {
      const len = Math.max(0.1, 8 / view.scale);
      for (let i = 0; i < live.particles.length; i += 3) {
        arrow(live.particles[i], live.particles[i + 1], live.particles[i + 2], len, "rgba(229, 62, 62, 0.7)", 1);
      }
    }
    polyline(live.plan, 2, "#2f855a", 3);
    polyline(live.local_plan, 2, "#3182ce", 3);
    if (live.goal) arrow(live.goal.x, live.goal.y, live.goal.yaw, 0.5, "#b83280", 3);
    if (show.scan.checked && live.scan) {
      ctx.fillStyle = "#e53e3e";
      const s = Math.max(2, Math.min(4, view.scale * 0.05));
      for (let i = 0; i < live.scan.length; i += 2) {
        const [x, y] = toScreen(live.scan[i], live.scan[i + 1]);
        ctx.fillRect(x - s / 2, y - s / 2, s, s);
      }
    }
    if (live.robot) drawRobot(live.robot);
  }
  if (aim) {
    const yaw = Math.atan2(aim.y1 - aim.y0, aim.x1 - aim.x0) || 0;
    arrow(aim.x0, aim.y0, yaw, Math.max(0.5, Math.hypot(aim.x1 - aim.x0, aim.y1 - aim.y0)),
          mode === "pose" ? "#38a169" : "#b83280", 3);
  }
}

let drawPending = false;
function requestDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { drawPending = false; draw(); });
}

// ---------------------------------------------------------------- status

function setText(id, text, cls) {
  const el = document.getElementById(id);
  el.textContent = text;
  el.className = cls || "";
}

function showStatus(live) {
  if (live.alive) setText("st-alive", live.alive.length ? live.alive.join(", ") : "none", live.alive.length ? "ok" : "warn");
  if (live.base) {
    setText("st-link", live.base.link, live.base.link === "connected" ? "ok" : "bad");
    setText("st-watchdog", live.base.watchdog_tripped ? "tripped" : "ok", live.base.watchdog_tripped ? "bad" : "ok");
  } else {
    setText("st-link", "no base state", "warn");
    setText("st-watchdog", "—");
  }
  if (live.robot) {
    const r = live.robot;
    setText("st-pose", `${r.x.toFixed(2)}, ${r.y.toFixed(2)} m, ${(r.yaw * 180 / Math.PI).toFixed(0)}° (${r.source}, ${r.frame})`);
  } else {
    setText("st-pose", "unknown", "warn");
  }
  if (live.converged === null || live.converged === undefined) {
    setText("st-loc", live.robot && live.robot.source === "amcl" ? "spread unknown" : "no AMCL pose", "warn");
  } else {
    const r = live.robot || {};
    const spread = r.std_xy_m != null ? ` (σ ${r.std_xy_m.toFixed(2)} m, ${(r.std_yaw_rad * 180 / Math.PI).toFixed(0)}°)` : "";
    setText("st-loc", (live.converged ? "converged" : "not converged") + spread, live.converged ? "ok" : "warn");
  }
  if (live.nav) {
    const n = live.nav;
    const cls = n.state === "failed" ? "bad" : n.state === "succeeded" ? "ok" : "";
    const extra = n.error_code ? ` ${n.error_code}` : n.distance_remaining_m ? ` ${n.distance_remaining_m.toFixed(2)} m to go` : "";
    setText("st-nav", n.state + extra, cls);
  } else {
    setText("st-nav", "no status", "warn");
  }
  setText("st-teleop", live.teleop ? "driving" : "idle", live.teleop ? "warn" : "");
}

function notice(level, text) {
  const box = document.getElementById("notices");
  const el = document.createElement("div");
  el.className = level;
  el.textContent = text;
  box.appendChild(el);
  setTimeout(() => el.remove(), 5000);
  while (box.children.length > 5) box.firstChild.remove();
}

// ---------------------------------------------------------------- socket

function send(command) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(command));
}

function connect() {
  const url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws";
  socket = new WebSocket(url);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => {
    state.connected = true;
    setText("connection", "connected", "ok");
  };
  socket.onclose = () => {
    state.connected = false;
    releaseAll();
    setText("connection", "disconnected: retrying…", "bad");
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    if (typeof event.data !== "string") { onBinary(event.data); return; }
    const message = JSON.parse(event.data);
    switch (message.kind) {
      case "hello":
        state.hello = message;
        document.getElementById("robot-name").textContent = message.robot;
        break;
      case "live":
        state.live = message;
        state.frames++;
        showStatus(message);
        requestDraw();
        break;
      case "notice":
        notice(message.level, message.text);
        break;
    }
  };
}

// ---------------------------------------------------------------- pointer tools

let aim = null;     // {x0, y0, x1, y1} while dragging a pose or goal
let panFrom = null; // {sx, sy, cx, cy} while panning

function setMode(next) {
  mode = next;
  for (const b of document.querySelectorAll("button.mode")) b.classList.toggle("active", b.dataset.mode === next);
  canvas.classList.toggle("aiming", next !== "pan");
}

canvas.addEventListener("pointerdown", (e) => {
  canvas.focus();
  canvas.setPointerCapture(e.pointerId);
  const [x, y] = toWorld(e.offsetX, e.offsetY);
  if (mode !== "pan" && e.button === 0) {
    aim = { x0: x, y0: y, x1: x, y1: y };
  } else {
    panFrom = { sx: e.offsetX, sy: e.offsetY, cx: view.cx, cy: view.cy };
  }
});

canvas.addEventListener("pointermove", (e) => {
  if (aim) {
    [aim.x1, aim.y1] = toWorld(e.offsetX, e.offsetY);
    requestDraw();
  } else if (panFrom) {
    view.cx = panFrom.cx - (e.offsetX - panFrom.sx) / view.scale;
    view.cy = panFrom.cy + (e.offsetY - panFrom.sy) / view.scale;
    requestDraw();
  }
});

canvas.addEventListener("pointerup", (e) => {
  if (aim) {
    [aim.x1, aim.y1] = toWorld(e.offsetX, e.offsetY);
    const dx = aim.x1 - aim.x0, dy = aim.y1 - aim.y0;
    const yaw = Math.hypot(dx, dy) * view.scale > 3 ? Math.atan2(dy, dx) : 0;
    send({ op: mode === "pose" ? "set_pose" : "goal", x: aim.x0, y: aim.y0, yaw });
    aim = null;
    setMode("pan");
    requestDraw();
  }
  panFrom = null;
});

canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  const [wx, wy] = toWorld(e.offsetX, e.offsetY);
  view.scale = Math.min(2000, Math.max(0.5, view.scale * Math.exp(-e.deltaY * 0.0015)));
  // Keep the point under the cursor where it is.
  const [nx, ny] = toWorld(e.offsetX, e.offsetY);
  view.cx += wx - nx;
  view.cy += wy - ny;
  requestDraw();
}, { passive: false });

canvas.addEventListener("contextmenu", (e) => e.preventDefault());

for (const b of document.querySelectorAll("button.mode")) b.addEventListener("click", () => setMode(b.dataset.mode));
document.getElementById("cancel").addEventListener("click", () => send({ op: "cancel" }));
document.getElementById("save-map").addEventListener("click", () => send({ op: "save_map" }));
document.getElementById("center").addEventListener("click", centerRobot);
for (const box of Object.values(show)) box.addEventListener("change", requestDraw);

// ---------------------------------------------------------------- teleop

// Keys held -> stick deflection (forward, left, counter-clockwise).
const KEYS = {
  w: [1, 0, 0], arrowup: [1, 0, 0], s: [-1, 0, 0], arrowdown: [-1, 0, 0],
  a: [0, 1, 0], d: [0, -1, 0], q: [0, 0, 1], arrowleft: [0, 0, 1],
  e: [0, 0, -1], arrowright: [0, 0, -1],
};
const held = new Map(); // source -> [vx, vy, wz]
let teleopTimer = null;
const speed = document.getElementById("speed");
speed.addEventListener("input", () => { document.getElementById("speed-out").textContent = speed.value; });

function deflection() {
  let vx = 0, vy = 0, wz = 0;
  for (const [x, y, z] of held.values()) { vx += x; vy += y; wz += z; }
  const clamp = (v) => Math.max(-1, Math.min(1, v)) * Number(speed.value);
  return { vx: clamp(vx), vy: clamp(vy), wz: clamp(wz) };
}

function teleopTick() {
  send({ op: "teleop", ...deflection() });
}

function press(source, stick) {
  held.set(source, stick);
  teleopTick();
  if (!teleopTimer) teleopTimer = setInterval(teleopTick, 100);
}

function release(source) {
  if (!held.delete(source)) return;
  if (held.size === 0) releaseAll();
}

function releaseAll() {
  held.clear();
  if (teleopTimer) { clearInterval(teleopTimer); teleopTimer = null; }
  for (const b of document.querySelectorAll("#pad button")) b.classList.remove("held");
  send({ op: "stop" });
}

function typing(e) {
  return e.target instanceof HTMLInputElement && e.target.type !== "checkbox" && e.target.type !== "range";
}

window.addEventListener("keydown", (e) => {
  if (typing(e) || e.ctrlKey || e.metaKey || e.altKey) return;
  const key = e.key.toLowerCase();
  if (key === " " || key === "escape") { e.preventDefault(); releaseAll(); return; }
  const stick = KEYS[key];
  if (!stick) return;
  e.preventDefault();
  if (!held.has("key:" + key)) press("key:" + key, stick);
});
window.addEventListener("keyup", (e) => release("key:" + e.key.toLowerCase()));
window.addEventListener("blur", releaseAll);
document.addEventListener("visibilitychange", () => { if (document.hidden) releaseAll(); });

for (const b of document.querySelectorAll("#pad button")) {
  const stick = b.dataset.teleop.split(",").map(Number);
  const source = "pad:" + b.dataset.teleop;
  b.addEventListener("pointerdown", (e) => {
    e.preventDefault();
    b.setPointerCapture(e.pointerId);
    if (stick.every((v) => v === 0)) { releaseAll(); return; }
    b.classList.add("held");
    press(source, stick);
  });
  const up = () => { b.classList.remove("held"); release(source); };
  b.addEventListener("pointerup", up);
  b.addEventListener("pointercancel", up);
  b.addEventListener("lostpointercapture", up);
}

window.addEventListener("resize", resize);
window.addEventListener("error", (e) => state.errors.push(String(e.message)));
resize();
connect();
