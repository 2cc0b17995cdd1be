// The live map: draws what groundstation/view/server.py forwards from the zenoh bus
// ({"key", "payload"} messages, docs/view.md) and sends the operator's commands back.
// Plain script, no build step and nothing fetched from elsewhere: labs fly offline.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";
const COLOURS = ["#1565c0", "#2e7d32", "#ef6c00", "#6a1b9a", "#00838f", "#ad1457"];
const TRAIL_STEP_M = 0.01;     // a trail point per centimetre moved, not per message
const TRAIL_POINTS = 20000;
const EVENTS_SHOWN = 200;
const DRONE_RADIUS_M = 0.15;  // until the state says its `body_radius_m`
const TRACK_COLOUR = "#c62828";  // a moving range object (a peer is drawn in its own colour)
const HEADING_M = 0.3;
const RECONNECT_MS = 2000;

const map = document.getElementById("map");
const world = document.getElementById("world");
const layer = (id) => document.getElementById(id);
const vehicles = new Map();    // name -> its drawing and latest figures
let socket = null;
let commandCount = 0;

function el(tag, attrs, parent) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [name, value] of Object.entries(attrs)) node.setAttribute(name, value);
  if (parent) parent.appendChild(node);
  return node;
}

function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); }

const finite = (v) => typeof v === "number" && Number.isFinite(v);
const fmt = (v, digits, unit) => (finite(v) ? v.toFixed(digits) + (unit || "") : "–");

function drawRoom(room) {
  document.getElementById("room-name").textContent = room.name;
  const r = room.room, t = room.tiles, margin = 0.15;
  map.setAttribute("viewBox", [r.x_min_m - margin, -(r.y_max_m + margin),
    r.x_max_m - r.x_min_m + 2 * margin, r.y_max_m - r.y_min_m + 2 * margin].join(" "));
  const grid = layer("grid");
  clear(grid);
  el("rect", {class: "wall", x: r.x_min_m, y: r.y_min_m, width: r.x_max_m - r.x_min_m,
    height: r.y_max_m - r.y_min_m}, grid);
  const half = t.side_m / 2;
  for (let i = 0; i < t.count_x; i++) {
    for (let j = 0; j < t.count_y; j++) {
      el("rect", {class: "tile", x: i * t.spacing_m - half, y: j * t.spacing_m - half,
        width: t.side_m, height: t.side_m, "stroke-width": 0.004}, grid);
    }
  }
  map.dataset.roomGoalX = room.goal.x_m;
  map.dataset.roomGoalY = room.goal.y_m;
}

function vehicle(name) {
  let v = vehicles.get(name);
  if (v) return v;
  const colour = COLOURS[vehicles.size % COLOURS.length];
  const drone = el("g", {class: "drone", id: "drone-" + name, "data-vehicle": name,
    visibility: "hidden"}, layer("drones"));
  el("circle", {r: DRONE_RADIUS_M, fill: colour, stroke: colour}, drone);
  el("line", {x1: 0, y1: 0, x2: HEADING_M, y2: 0, stroke: colour}, drone);
  const truth = el("circle", {class: "truth", id: "truth-" + name, r: DRONE_RADIUS_M,
    stroke: colour, visibility: "hidden"}, layer("truths"));
  const trail = el("polyline", {class: "trail", id: "trail-" + name, stroke: colour,
    points: ""}, layer("trails"));
  const goal = el("path", {class: "goal", id: "goal-" + name, stroke: colour,
    visibility: "hidden"}, layer("goals"));
  const card = document.createElement("div");
  card.className = "vehicle";
  card.id = "vehicle-" + name;
  card.style.borderColor = colour;
  document.getElementById("vehicles").appendChild(card);
  const option = document.createElement("option");
  option.value = option.textContent = name;
  document.getElementById("vehicle").appendChild(option);
  v = {name, colour, drone, truth, trail, goal, card, points: [], paths: new Map(),
    obstacles: null, moving: null, state: null, truthSample: null};
  vehicles.set(name, v);
  return v;
}

function onState(v, s) {
  v.state = s;
  const p = s.pose || {};
  if (finite(p.x_m) && finite(p.y_m)) {
    const yawDeg = finite(p.yaw_rad) ? p.yaw_rad * 180 / Math.PI : 0;
    v.drone.setAttribute("transform", `translate(${p.x_m} ${p.y_m}) rotate(${yawDeg})`);
    v.drone.setAttribute("visibility", "visible");
    Object.assign(v.drone.dataset, {x: p.x_m, y: p.y_m, yaw: finite(p.yaw_rad) ? p.yaw_rad : ""});
    const last = v.points[v.points.length - 1];
    if (!last || Math.hypot(last[0] - p.x_m, last[1] - p.y_m) >= TRAIL_STEP_M) {
      if (v.points.length >= TRAIL_POINTS) v.points.shift();
      v.points.push([p.x_m, p.y_m]);
      v.trail.setAttribute("points", v.points.map((q) => q.join(",")).join(" "));
      v.trail.dataset.points = v.points.length;
    }
  }
  if (finite(s.body_radius_m)) v.drone.firstChild.setAttribute("r", s.body_radius_m);
  const goal = (s.path || {}).goal;
  if (goal) drawGoal(v, goal);
  v.drone.dataset.phase = s.phase;
  if (v.name === selected()) document.body.dataset.phase = s.phase;
  showCard(v);
}

function drawGoal(v, goal) {
  const d = 0.12, x = goal.x_m, y = goal.y_m;
  v.goal.setAttribute("d", `M${x - d} ${y - d}L${x + d} ${y + d}M${x - d} ${y + d}L${x + d} ${y - d}`);
  v.goal.setAttribute("visibility", "visible");
  Object.assign(v.goal.dataset, {x, y});
}

function onPath(v, msg) {
  if (v.paths.size && msg.revision <= Math.max(...v.paths.keys())) {
    // Revisions count up within a flight: a lower one is the next flight of this vehicle.
    v.paths.clear();
    v.points = [];
    v.trail.setAttribute("points", "");
  }
  v.paths.set(msg.revision, msg);
  const newest = Math.max(...v.paths.keys());
  const current = layer("paths"), abandoned = layer("abandoned");
  for (const node of [...current.children, ...abandoned.children]) {
    if (node.dataset.vehicle === v.name) node.remove();
  }
  for (const [revision, path] of v.paths) {
    const points = path.waypoints.map((w) => w.join(",")).join(" ");
    const live = revision === newest;
    el("polyline", {class: live ? "path" : "path abandoned", points, stroke: v.colour,
      "data-vehicle": v.name, "data-revision": revision, "data-reason": path.reason},
      live ? current : abandoned);
  }
  if (msg.goal) drawGoal(v, msg.goal);
  countAll();
}

function onObstacles(v, msg) {
  v.obstacles = msg;
  const inflation = layer("inflation"), known = layer("known"), sensed = layer("sensed");
  for (const group of [inflation, known, sensed]) {
    for (const node of [...group.children]) if (node.dataset.vehicle === v.name) node.remove();
  }
  const m = msg.inflation_m || 0;
  const draw = (rect, cls, parent) => {
    // The planner's margin around a box is the box grown by m with rounded corners.
    el("rect", {class: "inflation", x: rect.x_m - m, y: rect.y_m - m, width: rect.width_m + 2 * m,
      height: rect.depth_m + 2 * m, rx: m, "data-vehicle": v.name}, inflation);
    el("rect", {class: "obstacle " + cls, x: rect.x_m, y: rect.y_m, width: rect.width_m,
      height: rect.depth_m, "data-vehicle": v.name}, parent);
  };
  msg.known.forEach((r) => draw(r, "known", known));
  msg.sensed.forEach((r) => draw(r, "sensed", sensed));
  countAll();
}

function onMoving(v, msg) {
  // What vehicle v's flight core tracks that moves: each other vehicle (in that vehicle's
  // colour) and each moving range object, where it was seen and its predicted track.
  v.moving = msg;
  const group = layer("moving");
  for (const node of [...group.children]) if (node.dataset.by === v.name) node.remove();
  for (const o of msg.objects) {
    if (!finite(o.x_m) || !finite(o.y_m)) continue;
    const peer = o.kind === "peer" ? vehicles.get(o.key.slice("peer:".length)) : null;
    const colour = peer ? peer.colour : TRACK_COLOUR;
    const g = el("g", {class: "moving " + o.kind, "data-by": v.name, "data-key": o.key,
      "data-x": o.x_m, "data-y": o.y_m, "data-age": o.age_s}, group);
    el("circle", {class: "moving-now", cx: o.x_m, cy: o.y_m, r: o.radius_m, fill: colour,
      stroke: colour}, g);
    const ahead = (o.prediction || []).filter((q) => finite(q.x_m) && finite(q.y_m));
    if (!ahead.length) continue;
    el("polyline", {class: "prediction", stroke: colour, "data-points": ahead.length,
      points: [[o.x_m, o.y_m], ...ahead.map((q) => [q.x_m, q.y_m])].map((q) => q.join(","))
        .join(" ")}, g);
    const end = ahead[ahead.length - 1];
    el("circle", {class: "prediction-end", cx: end.x_m, cy: end.y_m, r: end.radius_m,
      stroke: colour, "data-ahead": end.ahead_s}, g);
  }
  countAll();
}

function onTruth(v, t) {
  v.truthSample = t;
  if (!finite(t.x_m) || !finite(t.y_m)) return;
  v.truth.setAttribute("cx", t.x_m);
  v.truth.setAttribute("cy", t.y_m);
  v.truth.setAttribute("visibility", "visible");
  Object.assign(v.truth.dataset, {x: t.x_m, y: t.y_m});
  showCard(v);
}

function onCamera(v, msg) {
  // The selected vehicle's frames only: one picture, the vehicle the operator commands.
  if (v.name !== selected()) return;
  const box = document.getElementById("camera");
  document.getElementById("camera-panel").hidden = false;
  document.getElementById("camera-image").src = "data:image/jpeg;base64," + msg.jpeg_base64;
  const overlay = document.getElementById("camera-tiles");
  // Pixel centres are at integers (OpenCV's), so the first pixel spans -0.5 .. 0.5.
  overlay.setAttribute("viewBox", `-0.5 -0.5 ${msg.width_px} ${msg.height_px}`);
  clear(overlay);
  const nearest = msg.fix ? msg.fix.tile.join(",") : "";
  for (const tile of msg.tiles) {
    const code = tile.code.join(",");
    const kind = !tile.read ? "not-read" : code === nearest ? "nearest" : "read";
    el("polygon", {class: `camera-tile ${kind}`, "data-code": code,
      points: tile.corners_px.map((c) => c.join(",")).join(" ")}, overlay);
    const [u, v0] = tile.corners_px[0];
    el("text", {class: "camera-code", x: u, y: v0}, overlay).textContent = code;
  }
  document.getElementById("camera-caption").textContent = msg.fix
    ? `${v.name} ${fmt(msg.time_s, 1, " s")}: ${msg.fix.tiles_seen} tile(s) read`
    : `${v.name} ${fmt(msg.time_s, 1, " s")}: no fix`;
  Object.assign(box.dataset, {vehicle: v.name, sequence: msg.sequence, tiles: msg.tiles.length,
    read: msg.tiles.filter((t) => t.read).length, updates: (Number(box.dataset.updates) || 0) + 1});
}

function onEvent(msg) {
  const list = document.getElementById("events");
  const item = document.createElement("li");
  item.className = msg.kind;
  item.textContent = `${fmt(msg.time_s, 1, " s")} ${msg.vehicle} ${msg.kind}: ${msg.message}`;
  list.insertBefore(item, list.firstChild);
  while (list.children.length > EVENTS_SHOWN) list.lastChild.remove();
  list.dataset.count = (Number(list.dataset.count) || 0) + 1;
}

function countAll() {
  let sensed = 0, revisions = 0, abandoned = 0;
  for (const v of vehicles.values()) {
    sensed += v.obstacles ? v.obstacles.sensed.length : 0;
    revisions += v.paths.size;
    abandoned += Math.max(0, v.paths.size - 1);
  }
  Object.assign(map.dataset, {sensedCount: sensed, pathRevisions: revisions,
    abandonedPaths: abandoned, movingCount: layer("moving").children.length});
}

function showCard(v) {
  const s = v.state || {}, p = s.pose || {}, path = s.path || {}, tick = s.tick || {};
  const e = s.estimate || {}, t = v.truthSample;
  const truthError = t && finite(p.x_m) && finite(t.x_m)
    ? Math.hypot(p.x_m - t.x_m, p.y_m - t.y_m) * 100 : null;
  const rows = [
    ["phase", s.phase || "–"],
    ["x, y, z", `${fmt(p.x_m, 2)}, ${fmt(p.y_m, 2)}, ${fmt(p.z_m, 2)} m`],
    ["heading", fmt(finite(p.yaw_rad) ? p.yaw_rad * 180 / Math.PI : null, 1, "°")],
    ["path error", fmt(finite(path.error_m) ? path.error_m * 100 : null, 1, " cm")],
    ["to goal", fmt(path.distance_to_goal_m, 2, " m")],
    ["estimate", `σ ${fmt(e.sigma_m, 3, " m")} ${e.fresh ? "fresh" : "stale"}`],
    ["ticks", `${tick.count ?? "–"} (${tick.overruns ?? "–"} overruns)`],
    ["compute p99", fmt(tick.compute_ms_p99, 1, " ms")],
    ["latency p99", fmt(tick.latency_ms_p99, 1, " ms")],
    ["battery", fmt(s.battery_pct, 0, " %")],
  ];
  if (v.moving) rows.push(["tracks", v.moving.objects.map((o) => o.key).join(", ") || "none"]);
  if (truthError !== null) rows.push(["from truth", fmt(truthError, 1, " cm")]);
  const title = document.createElement("strong");
  title.textContent = v.name;
  const list = document.createElement("dl");
  for (const [name, value] of rows) {
    const dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = name;
    dd.textContent = value;
    list.append(dt, dd);
  }
  v.card.replaceChildren(title, list);
  Object.assign(v.card.dataset, {phase: s.phase || "", ticks: tick.count ?? "",
    overruns: tick.overruns ?? "", pathError: finite(path.error_m) ? path.error_m : ""});
}

function selected() {
  const choice = document.getElementById("vehicle").value;
  return choice || (vehicles.size ? vehicles.keys().next().value : "");
}

function onReply(reply) {
  const out = document.getElementById("reply");
  const answer = reply.answer;
  const what = `${reply.command} → ${reply.vehicle}`;
  if (answer) {
    out.textContent = `${what}: ${answer.accepted ? "accepted" : "refused: " + answer.reason}`;
    out.dataset.accepted = answer.accepted ? "true" : "false";
  } else {
    out.textContent = `${what}: not sent: ${reply.error}`;
    out.dataset.accepted = "false";
  }
  out.dataset.id = reply.id ?? "";
}

function reset() {
  for (const id of ["inflation", "known", "sensed", "abandoned", "paths", "trails", "goals",
    "moving", "truths", "drones"]) clear(layer(id));
  vehicles.clear();
  document.getElementById("vehicles").replaceChildren();
  document.getElementById("vehicle").replaceChildren();
  countAll();
}

function receive(event) {
  const {key, payload} = JSON.parse(event.data);
  if (key === "room") { reset(); drawRoom(payload); return; }
  if (key === "reply") { onReply(payload); return; }
  const [root, name, topic] = key.split("/");
  const v = vehicle(payload.vehicle || name);
  if (root === "sim" && topic === "truth") onTruth(v, payload);
  else if (topic === "state") onState(v, payload);
  else if (topic === "path") onPath(v, payload);
  else if (topic === "obstacles") onObstacles(v, payload);
  else if (topic === "moving") onMoving(v, payload);
  else if (topic === "events") onEvent(payload);
  else if (topic === "camera") onCamera(v, payload);
}

function send(command, extra) {
  const vehicleName = selected();
  const out = document.getElementById("reply");
  if (!socket || socket.readyState !== WebSocket.OPEN || !vehicleName) {
    out.textContent = `${command}: not sent: no ground station connected`;
    out.dataset.accepted = "false";
    return;
  }
  commandCount += 1;
  out.textContent = `${command} → ${vehicleName}: sent, waiting for the reply…`;
  out.dataset.accepted = "";
  socket.send(JSON.stringify({command, vehicle: vehicleName, id: "page-" + commandCount,
    ...extra}));
}

map.addEventListener("click", (event) => {
  const point = map.createSVGPoint();
  point.x = event.clientX;
  point.y = event.clientY;
  const room = point.matrixTransform(world.getScreenCTM().inverse());
  send("goal", {x_m: Math.round(room.x * 100) / 100, y_m: Math.round(room.y * 100) / 100});
});
document.getElementById("land").addEventListener("click", () => send("land", {}));
document.getElementById("abort").addEventListener("click", () => send("abort", {}));
document.getElementById("vehicle").addEventListener("change", () => {
  const v = vehicles.get(selected());
  document.body.dataset.phase = v && v.state ? v.state.phase : "";
});

function connect() {
  const connection = document.getElementById("connection");
  socket = new WebSocket(`ws://${location.host}/ws`);
  socket.addEventListener("open", () => {
    document.body.dataset.connected = "true";
    connection.textContent = `connected to ${location.host}`;
  });
  socket.addEventListener("message", receive);
  socket.addEventListener("close", () => {
    // The picture stays (a landed flight's last state); try again for the next flight.
    document.body.dataset.connected = "false";
    connection.textContent = "disconnected: retrying";
    setTimeout(connect, RECONNECT_MS);
  });
}

connect();
