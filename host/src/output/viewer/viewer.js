// flocktune run viewer: plays back a run folder drawn on a canvas.
// Hand-written, no libraries; the data is the JSON element above.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("flocktune-data").textContent);
  const meta = data.meta;
  const q = data.q;
  const D = meta.dimension;
  const K = meta.robots.length;
  const FRAMES = meta.steps.length;
  const TRAIL = 60; // frames of trail behind each robot
  const $ = (id) => document.getElementById(id);

  const state = {
    frame: 0,
    playing: false,
    speed: 1,
    time: meta.t[0] || 0, // run time the playback is at
    lastWall: 0,
    yaw: -35 * Math.PI / 180,
    pitch: 25 * Math.PI / 180,
    trails: false,
    rdisks: false,
    paths: true,
    follow: false,
    contacts: 0,
    touching: 0,
  };

  const isHil = new Uint8Array(K);
  meta.robots.forEach((r, k) => { if (r < meta.hil_robots) isHil[k] = 1; });

  function at(frame, k, c) { return q[(frame * K + k) * D + c]; }
  function point(frame, k) {
    const p = [at(frame, k, 0), at(frame, k, 1), D === 3 ? at(frame, k, 2) : 0];
    return p;
  }

  // Scene extent in run coordinates: robots, paths and spheres.
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  function grow(p, pad) {
    for (let c = 0; c < 3; c++) {
      if (p[c] === null || !isFinite(p[c])) return;
    }
    for (let c = 0; c < 3; c++) { lo[c] = Math.min(lo[c], p[c] - pad); hi[c] = Math.max(hi[c], p[c] + pad); }
  }
  for (let f = 0; f < FRAMES; f++) {
    for (let k = 0; k < K; k++) grow(point(f, k), meta.radius);
    grow(meta.com[f], 0);
    grow(meta.target[f], 0);
  }
  for (const o of meta.obstacles) if (o.kind === "sphere") grow(o.centre, o.radius);
  if (!isFinite(lo[0])) { lo.fill(-1); hi.fill(1); }
  if (D === 2) { lo[2] = 0; hi[2] = 0; }
  const centre = [0, 1, 2].map((c) => (lo[c] + hi[c]) / 2);
  const extent = Math.max(1e-9, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);

  // Run coordinates to view coordinates [u (right), v (up), depth (away)].
  function project(p) {
    const x = p[0] - centre[0], y = p[1] - centre[1], z = (p[2] || 0) - centre[2];
    if (D === 2) return [x, y, 0];
    const cy = Math.cos(state.yaw), sy = Math.sin(state.yaw);
    const x1 = x * cy - y * sy, y1 = x * sy + y * cy;
    const cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
    return [x1, y1 * sp + z * cp, y1 * cp - z * sp];
  }

  const scene = $("scene");
  const ctx = scene.getContext("2d");
  let view = { scale: 1, ox: 0, oy: 0, w: 1, h: 1 };

  function fit() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(scene.clientWidth * dpr)), h = Math.max(1, Math.round(scene.clientHeight * dpr));
    if (scene.width !== w || scene.height !== h) { scene.width = w; scene.height = h; }
    let halfU, halfV;
    if (D === 2) { halfU = (hi[0] - lo[0]) / 2 || 1; halfV = (hi[1] - lo[1]) / 2 || 1; }
    else { halfU = extent; halfV = extent; }
    let scale = 0.94 * Math.min(w / (2 * halfU), h / (2 * halfV));
    let ox = w / 2, oy = h / 2;
    if (state.follow) {
      // Zoomed on the flock now: its robots and their ranges fill the view.
      let u0 = Infinity, u1 = -Infinity, v0 = Infinity, v1 = -Infinity;
      for (let k = 0; k < K; k++) {
        const p = point(state.frame, k);
        if (!finite3(p)) continue;
        const v = project(p);
        u0 = Math.min(u0, v[0]); u1 = Math.max(u1, v[0]); v0 = Math.min(v0, v[1]); v1 = Math.max(v1, v[1]);
      }
      if (isFinite(u0)) {
        const pad = Math.max(meta.range, 4 * meta.radius);
        const du = u1 - u0 + 2 * pad, dv = v1 - v0 + 2 * pad;
        scale = 0.94 * Math.min(w / du, h / dv);
        ox = w / 2 - scale * (u0 + u1) / 2;
        oy = h / 2 + scale * (v0 + v1) / 2;
      }
    }
    view = { scale, ox, oy, w, h, dpr };
  }
  function toScreen(p) {
    const v = project(p);
    return [view.ox + v[0] * view.scale, view.oy - v[1] * view.scale, v[2]];
  }
  const finite3 = (p) => p[0] !== null && p[1] !== null && p[2] !== null && isFinite(p[0]) && isFinite(p[1]) && isFinite(p[2]);

  // Pairs in contact and robots touching an obstacle, by the run's definitions
  // (distance below meta.contact_distance; clearance below meta.touch_clearance).
  function clearance(o, p) {
    if (o.kind === "sphere") return Math.hypot(p[0] - o.centre[0], p[1] - o.centre[1], p[2] - o.centre[2]) - o.radius;
    return o.normal[0] * (p[0] - o.point[0]) + o.normal[1] * (p[1] - o.point[1]) + o.normal[2] * (p[2] - o.point[2]);
  }
  function marks(frame) {
    const contact = new Uint8Array(K), touching = new Uint8Array(K);
    const cell = meta.contact_distance > 0 ? meta.contact_distance : 1;
    const grid = new Map();
    const pts = [];
    for (let k = 0; k < K; k++) {
      const p = point(frame, k);
      pts.push(p);
      if (!finite3(p)) continue;
      const key = Math.floor(p[0] / cell) + "," + Math.floor(p[1] / cell) + "," + Math.floor(p[2] / cell);
      let list = grid.get(key);
      if (!list) { list = []; grid.set(key, list); }
      list.push(k);
    }
    const pairs = [];
    const reach = D === 3 ? 1 : 0;
    for (let k = 0; k < K; k++) {
      const p = pts[k];
      if (!finite3(p)) continue;
      const cx = Math.floor(p[0] / cell), cy = Math.floor(p[1] / cell), cz = Math.floor(p[2] / cell);
      for (let dx = -1; dx <= 1; dx++) for (let dy = -1; dy <= 1; dy++) for (let dz = -reach; dz <= reach; dz++) {
        const list = grid.get((cx + dx) + "," + (cy + dy) + "," + (cz + dz));
        if (!list) continue;
        for (const l of list) {
          if (l <= k) continue;
          const o = pts[l];
          if (Math.hypot(p[0] - o[0], p[1] - o[1], p[2] - o[2]) < meta.contact_distance) {
            contact[k] = 1; contact[l] = 1; pairs.push([k, l]);
          }
        }
      }
      for (const ob of meta.obstacles) if (clearance(ob, p) < meta.touch_clearance) touching[k] = 1;
    }
    return { contact, touching, pairs };
  }

  const colours = { robot: "#0072b2", hil: "#e69f00", bad: "#d00000", target: "#009e73", com: "#cc79a7", obstacle: "#5a5a5a", trail: "rgba(0,114,178,0.25)", rdisk: "rgba(0,114,178,0.07)" };

  function drawObstacles() {
    ctx.fillStyle = "rgba(90,90,90,0.35)";
    ctx.strokeStyle = colours.obstacle;
    ctx.lineWidth = 1.5 * view.dpr;
    for (const o of meta.obstacles) {
      if (o.kind === "sphere") {
        const c = toScreen(o.centre);
        ctx.beginPath();
        ctx.arc(c[0], c[1], Math.max(1, o.radius * view.scale), 0, 2 * Math.PI);
        ctx.fill(); ctx.stroke();
      } else {
        // A wall: a line (2-D) or a square patch of its plane (3-D), 2 x extent wide.
        const n = o.normal, L = 2 * extent;
        let a = Math.abs(n[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
        if (D === 2) a = [0, 0, 1];
        const t1 = [n[1] * a[2] - n[2] * a[1], n[2] * a[0] - n[0] * a[2], n[0] * a[1] - n[1] * a[0]];
        const l1 = Math.hypot(t1[0], t1[1], t1[2]) || 1;
        for (let c = 0; c < 3; c++) t1[c] /= l1;
        const t2 = [n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0]];
        const base = o.point;
        const corner = (s, r) => toScreen([0, 1, 2].map((c) => base[c] + L * (s * t1[c] + r * t2[c])));
        ctx.beginPath();
        if (D === 2) {
          const a1 = corner(-1, 0), a2 = corner(1, 0);
          ctx.moveTo(a1[0], a1[1]); ctx.lineTo(a2[0], a2[1]);
        } else {
          const cs = [corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)];
          ctx.moveTo(cs[0][0], cs[0][1]);
          for (const c of cs.slice(1)) ctx.lineTo(c[0], c[1]);
          ctx.closePath();
        }
        ctx.stroke();
      }
    }
  }

  function polyline(points, upto, colour, dash) {
    ctx.strokeStyle = colour;
    ctx.lineWidth = 1.5 * view.dpr;
    ctx.setLineDash(dash || []);
    ctx.beginPath();
    let open = false;
    for (let f = 0; f <= upto; f++) {
      const p = points[f];
      if (!p || !finite3(p)) { open = false; continue; }
      const s = toScreen(p);
      if (open) ctx.lineTo(s[0], s[1]); else { ctx.moveTo(s[0], s[1]); open = true; }
    }
    ctx.stroke();
    ctx.setLineDash([]);
  }

  function drawAxes() {
    if (D !== 3) return;
    const o = [view.w - 60 * view.dpr, view.h - 50 * view.dpr];
    const names = ["x", "y", "z"];
    ctx.font = (11 * view.dpr) + "px sans-serif";
    for (let c = 0; c < 3; c++) {
      const e = [0, 0, 0]; e[c] = 1;
      const cy = Math.cos(state.yaw), sy = Math.sin(state.yaw), cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
      const x1 = e[0] * cy - e[1] * sy, y1 = e[0] * sy + e[1] * cy;
      const u = x1, v = y1 * sp + e[2] * cp;
      const L = 30 * view.dpr;
      ctx.strokeStyle = "#888"; ctx.fillStyle = "#555";
      ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(o[0] + u * L, o[1] - v * L); ctx.stroke();
      ctx.fillText(names[c], o[0] + u * (L + 6 * view.dpr), o[1] - v * (L + 6 * view.dpr));
    }
  }

  function draw() {
    fit();
    const f = state.frame;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.clearRect(0, 0, view.w, view.h);
    drawObstacles();
    if (state.paths) {
      polyline(meta.target, FRAMES - 1, "rgba(0,158,115,0.35)", [6 * view.dpr, 4 * view.dpr]);
      polyline(meta.target, f, colours.target);
      polyline(meta.com, f, colours.com);
    }
    if (state.trails) {
      ctx.strokeStyle = colours.trail;
      ctx.lineWidth = 1 * view.dpr;
      const from = Math.max(0, f - TRAIL);
      ctx.beginPath();
      for (let k = 0; k < K; k++) {
        let open = false;
        for (let g = from; g <= f; g++) {
          const p = point(g, k);
          if (!finite3(p)) { open = false; continue; }
          const s = toScreen(p);
          if (open) ctx.lineTo(s[0], s[1]); else { ctx.moveTo(s[0], s[1]); open = true; }
        }
      }
      ctx.stroke();
    }
    const m = marks(f);
    state.contacts = m.pairs.length;
    state.touching = m.touching.reduce((a, b) => a + b, 0);
    const screen = [];
    for (let k = 0; k < K; k++) {
      const p = point(f, k);
      if (finite3(p)) screen.push([k, toScreen(p)]);
    }
    if (D === 3) screen.sort((a, b) => b[1][2] - a[1][2]); // far first
    if (state.rdisks) {
      ctx.fillStyle = colours.rdisk;
      ctx.strokeStyle = "rgba(0,114,178,0.25)";
      ctx.lineWidth = 1 * view.dpr;
      for (const [, s] of screen) {
        ctx.beginPath(); ctx.arc(s[0], s[1], meta.range * view.scale, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      }
    }
    // Pairs in contact joined by a red line.
    ctx.strokeStyle = colours.bad;
    ctx.lineWidth = 2 * view.dpr;
    ctx.beginPath();
    for (const [a, b] of m.pairs) {
      const sa = toScreen(point(f, a)), sb = toScreen(point(f, b));
      ctx.moveTo(sa[0], sa[1]); ctx.lineTo(sb[0], sb[1]);
    }
    ctx.stroke();
    const r = Math.max(1, meta.radius * view.scale);
    for (const [k, s] of screen) {
      const bad = m.contact[k] || m.touching[k];
      ctx.beginPath();
      ctx.arc(s[0], s[1], r, 0, 2 * Math.PI);
      ctx.fillStyle = bad ? colours.bad : isHil[k] ? colours.hil : colours.robot;
      ctx.fill();
      if (isHil[k]) {
        // A ring around it, visible however small the disc.
        ctx.beginPath();
        ctx.arc(s[0], s[1], Math.max(r + 2 * view.dpr, 5 * view.dpr), 0, 2 * Math.PI);
        ctx.lineWidth = 2 * view.dpr;
        ctx.strokeStyle = bad ? "#600" : "#7a4f00";
        ctx.stroke();
      }
    }
    // The target and the centre of mass now.
    const mark = (p, colour, cross) => {
      if (!p || !finite3(p)) return;
      const s = toScreen(p), a = 6 * view.dpr;
      ctx.strokeStyle = colour; ctx.lineWidth = 2 * view.dpr;
      ctx.beginPath();
      if (cross) { ctx.moveTo(s[0] - a, s[1] - a); ctx.lineTo(s[0] + a, s[1] + a); ctx.moveTo(s[0] - a, s[1] + a); ctx.lineTo(s[0] + a, s[1] - a); }
      else ctx.arc(s[0], s[1], a, 0, 2 * Math.PI);
      ctx.stroke();
    };
    mark(meta.target[f], colours.target, false);
    mark(meta.com[f], colours.com, true);
    drawAxes();
    drawCharts();
    const step = meta.steps[f], t = meta.t[f];
    $("clock").textContent = "step " + step + " of " + meta.steps[FRAMES - 1] + " \u00b7 t = " + t.toFixed(3) + " s";
    $("scrub").value = String(f);
    const pairs = meta.colliding_pairs[f];
    $("status").textContent = "frame " + (f + 1) + " of " + FRAMES +
      " \u00b7 pairs in contact: " + (pairs === null ? state.contacts : pairs) +
      (pairs !== null && K < meta.agents ? " (drawn robots: " + state.contacts + ")" : "") +
      " \u00b7 robots touching an obstacle: " + state.touching +
      " \u00b7 CoM error " + fmt(meta.com_error[f]);
    $("play").textContent = state.playing ? "Pause" : "Play";
  }

  function fmt(v) { return v === null || v === undefined ? "\u2013" : v === 0 ? "0" : Math.abs(v) >= 1000 || Math.abs(v) < 0.01 ? v.toExponential(2) : v.toFixed(3); }

  // Charts: one series against step, with a cursor at the current frame.
  const charts = [
    { canvas: $("chart-com"), series: meta.com_error, colour: colours.com },
    { canvas: $("chart-f"), series: meta.f_so_far, colour: colours.robot },
    { canvas: $("chart-sep"), series: meta.min_pair_distance, colour: colours.target, line: meta.contact_distance },
  ];
  for (const c of charts) {
    let a = Infinity, b = -Infinity;
    for (const v of c.series) if (v !== null && isFinite(v)) { a = Math.min(a, v); b = Math.max(b, v); }
    if (c.line !== undefined && isFinite(a)) { a = Math.min(a, c.line); b = Math.max(b, c.line); }
    if (!isFinite(a)) { a = 0; b = 1; }
    if (b - a < 1e-12) { b = a + 1; }
    a = Math.min(a, 0) === 0 && a >= 0 && a < 0.2 * b ? 0 : a;
    c.lo = a; c.hi = b;
  }
  function drawCharts() {
    const s0 = meta.steps[0], s1 = meta.steps[FRAMES - 1] || 1;
    for (const c of charts) {
      const cv = c.canvas, g = cv.getContext("2d");
      const dpr = window.devicePixelRatio || 1;
      const w = Math.max(1, Math.round(cv.clientWidth * dpr)), h = Math.max(1, Math.round(cv.clientHeight * dpr));
      if (cv.width !== w || cv.height !== h) { cv.width = w; cv.height = h; }
      g.clearRect(0, 0, w, h);
      const left = 44 * dpr, right = w - 6 * dpr, top = 6 * dpr, bottom = h - 16 * dpr;
      const X = (step) => left + (right - left) * (s1 === s0 ? 0 : (step - s0) / (s1 - s0));
      const Y = (v) => bottom - (bottom - top) * (v - c.lo) / (c.hi - c.lo);
      g.strokeStyle = "#bbb"; g.lineWidth = 1;
      g.strokeRect(left, top, right - left, bottom - top);
      g.fillStyle = "#555"; g.font = (10 * dpr) + "px sans-serif";
      g.textAlign = "right";
      g.fillText(fmt(c.hi), left - 3 * dpr, top + 8 * dpr);
      g.fillText(fmt(c.lo), left - 3 * dpr, bottom);
      g.textAlign = "left";
      g.fillText("step " + s0, left, h - 3 * dpr);
      g.textAlign = "right";
      g.fillText(String(s1), right, h - 3 * dpr);
      if (c.line !== undefined) {
        g.strokeStyle = colours.bad; g.setLineDash([4 * dpr, 3 * dpr]);
        g.beginPath(); g.moveTo(left, Y(c.line)); g.lineTo(right, Y(c.line)); g.stroke();
        g.setLineDash([]);
      }
      g.strokeStyle = c.colour; g.lineWidth = 1.5 * dpr;
      g.beginPath();
      let open = false;
      for (let f = 0; f < FRAMES; f++) {
        const v = c.series[f];
        if (v === null || !isFinite(v)) { open = false; continue; }
        if (open) g.lineTo(X(meta.steps[f]), Y(v)); else { g.moveTo(X(meta.steps[f]), Y(v)); open = true; }
      }
      g.stroke();
      const x = X(meta.steps[state.frame]);
      g.strokeStyle = "#d00000"; g.lineWidth = 1 * dpr;
      g.beginPath(); g.moveTo(x, top); g.lineTo(x, bottom); g.stroke();
    }
  }

  // Playback: run time advances by wall time x speed; the frame shown is the
  // last one recorded at or before it.
  function frameAt(time) {
    let a = 0, b = FRAMES - 1;
    if (time >= meta.t[b]) return b;
    while (a < b) {
      const mid = (a + b + 1) >> 1;
      if (meta.t[mid] <= time) a = mid; else b = mid - 1;
    }
    return a;
  }
  function tick(now) {
    if (!state.playing) return;
    const dt = Math.min(0.25, (now - state.lastWall) / 1000);
    state.lastWall = now;
    state.time += dt * state.speed;
    const f = frameAt(state.time);
    if (f !== state.frame) { state.frame = f; draw(); }
    if (f >= FRAMES - 1) { pause(); return; }
    requestAnimationFrame(tick);
  }
  function play() {
    if (state.playing) return;
    if (state.frame >= FRAMES - 1) seek(0);
    state.playing = true;
    state.time = meta.t[state.frame];
    state.lastWall = performance.now();
    $("play").textContent = "Pause";
    requestAnimationFrame(tick);
  }
  function pause() { state.playing = false; $("play").textContent = "Play"; }
  function seek(k) {
    const f = Math.max(0, Math.min(FRAMES - 1, Math.round(Number(k)) || 0));
    state.frame = f;
    state.time = meta.t[f];
    draw();
    return meta.steps[f];
  }
  function rotate(dyaw, dpitch) {
    if (D !== 3) return false;
    state.yaw += dyaw * Math.PI / 180;
    state.pitch = Math.max(-Math.PI / 2, Math.min(Math.PI / 2, state.pitch + dpitch * Math.PI / 180));
    draw();
    return true;
  }

  // Controls.
  $("scrub").max = String(FRAMES - 1);
  $("play").addEventListener("click", () => (state.playing ? pause() : play()));
  $("speed").addEventListener("change", (e) => { state.speed = Number(e.target.value) || 1; });
  $("scrub").addEventListener("input", (e) => { pause(); seek(e.target.value); });
  for (const name of ["trails", "rdisks", "paths", "follow"]) {
    $(name).checked = state[name];
    $(name).addEventListener("change", (e) => { state[name] = e.target.checked; draw(); });
  }
  document.addEventListener("keydown", (e) => {
    // A focused control takes its own keys (a slider's arrows, a box's space).
    if (e.target && ["SELECT", "INPUT", "BUTTON", "TEXTAREA"].includes(e.target.tagName)) return;
    if (e.key === " ") { e.preventDefault(); state.playing ? pause() : play(); }
    else if (e.key === "ArrowRight") { pause(); seek(state.frame + 1); }
    else if (e.key === "ArrowLeft") { pause(); seek(state.frame - 1); }
  });
  if (D === 3) {
    scene.classList.add("turnable");
    $("resetview").hidden = false;
    $("hint").textContent = "drag the view to turn it";
    $("resetview").addEventListener("click", () => { state.yaw = -35 * Math.PI / 180; state.pitch = 25 * Math.PI / 180; draw(); });
    let drag = null;
    scene.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; scene.setPointerCapture(e.pointerId); });
    scene.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag[0], dy = e.clientY - drag[1];
      drag = [e.clientX, e.clientY];
      rotate(dx * 0.5, dy * 0.5);
    });
    const end = () => { drag = null; };
    scene.addEventListener("pointerup", end);
    scene.addEventListener("pointercancel", end);
  }
  window.addEventListener("resize", draw);

  // What the page says about the run.
  document.title = "flocktune: " + meta.scenario + " (" + meta.agents + " robots, " + D + "-D)";
  $("title").textContent = "flocktune run: " + meta.scenario;
  const facts = [meta.agents + " robots", D + "-D", "dt = " + meta.dt + " s",
    "F = " + (meta.cost_f === null ? "undefined" : meta.cost_f.toFixed(4)), meta.collisions + " pairs came into contact"];
  if (meta.hil_robots > 0) facts.push(meta.hil_robots + " robots on firmware images (HIL)" +
    (meta.identical_to_native === true ? ", identical to the native run" : meta.identical_to_native === false ? ", differing from the native run" : ""));
  $("facts").textContent = facts.join(" \u00b7 ");
  const legend = [["robot", colours.robot, "robot (disc of radius " + meta.radius + (meta.radius_recorded ? "" : ", not recorded: a default") + ")"]];
  if (meta.hil_robots > 0) legend.push(["hil", colours.hil, "robot on a firmware image (QEMU)"]);
  legend.push(["bad", colours.bad, "in contact (closer than " + meta.contact_distance + ") or touching an obstacle"]);
  legend.push(["target", colours.target, "target and its path"]);
  legend.push(["com", colours.com, "centre of mass and its path"]);
  const lg = $("legend");
  for (const [, colour, text] of legend) {
    const s = document.createElement("span"), i = document.createElement("i");
    i.style.background = colour; s.appendChild(i); s.appendChild(document.createTextNode(text)); lg.appendChild(s);
  }
  $("f-caption").textContent = "F so far (equation (7) up to t; the run's F = " + (meta.cost_f === null ? "undefined" : meta.cost_f.toFixed(4)) + ")";
  $("decimation").textContent = (meta.thinned ? "Thinned to fit the page: " : "Shown: ") + meta.decimation + "." +
    " r = " + meta.range + " (r-disks).";
  for (const w of meta.warnings) { const li = document.createElement("li"); li.textContent = w; $("warnings").appendChild(li); }

  // The page's interface for tests and scripts.
  window.flocktuneViewer = {
    ready: true,
    frames: () => FRAMES,
    frame: () => state.frame,
    step: () => meta.steps[state.frame],
    stepOf: (k) => meta.steps[k],
    seek,
    play,
    pause,
    playing: () => state.playing,
    setSpeed: (x) => { state.speed = Number(x) || 1; $("speed").value = String(x); return state.speed; },
    positions: () => { const out = []; for (let k = 0; k < K; k++) { const p = []; for (let c = 0; c < D; c++) p.push(at(state.frame, k, c)); out.push(p); } return out; },
    robots: () => meta.robots.slice(),
    hilRobots: () => meta.robots.filter((r) => r < meta.hil_robots),
    rotate,
    view: () => ({ yaw: state.yaw * 180 / Math.PI, pitch: state.pitch * 180 / Math.PI }),
    setOption: (name, on) => { if (!(name in state) || typeof state[name] !== "boolean" || name === "playing") return false; state[name] = !!on; $(name).checked = !!on; draw(); return true; },
    marked: () => ({ contacts: state.contacts, touching: state.touching }),
    info: () => ({ dimension: D, agents: meta.agents, robots: K, frames: FRAMES, recordedFrames: meta.recorded_frames, thinned: meta.thinned, decimation: meta.decimation, radius: meta.radius, contactDistance: meta.contact_distance }),
  };
  seek(0);
})();
