// The replay viewer of pursuit_physics: one episode at a time, a frame per step, every view kept in step.
// The page's payload is zlib-compressed: "PPRP", a little-endian uint32 length, that many bytes of
// JSON, then the beliefs' bytes (see pursuit_physics/replay.py). No library, no network.
"use strict";

(function () {
  const COLOURS = { pursuer: "#d62728", evader: "#1f77b4", wall: "#282828", solid: "#969696", grid: "#e2e2de",
                    belief: [148, 0, 211], repeat: "#ff8c00", capture: "#ffaa00" };
  const SECTOR_NAMES = {
    4: ["ahead", "to the left", "behind", "to the right"],
    8: ["ahead", "ahead-left", "to the left", "behind-left", "behind", "behind-right", "to the right", "ahead-right"],
  };
  const TRAIL = 30;
  const BASE_FPS = 10;
  const CANVAS_SIDE = 640;

  let data = null; // the header
  let blob = null; // the beliefs' bytes
  const view = { episode: 0, t: 0, playing: false, speed: 1, timer: null, beliefOf: 0 };

  function el(tag, attrs, ...children) {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === "class") node.className = v;
      else if (k === "text") node.textContent = v;
      else node.setAttribute(k, v);
    }
    for (const child of children) node.append(child);
    return node;
  }

  async function decode() {
    const text = document.getElementById("replay-data").textContent.trim();
    const packed = Uint8Array.from(atob(text), (c) => c.charCodeAt(0));
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("deflate"));
    const raw = new Uint8Array(await new Response(stream).arrayBuffer());
    const magic = String.fromCharCode(raw[0], raw[1], raw[2], raw[3]);
    if (magic !== "PPRP") throw new Error("not a replay payload");
    const size = new DataView(raw.buffer, raw.byteOffset + 4, 4).getUint32(0, true);
    const header = JSON.parse(new TextDecoder().decode(raw.subarray(8, 8 + size)));
    return [header, raw.subarray(8 + size)];
  }

  // ------------------------------------------------------------------ the episode's arrays

  function ep() { return data.episodes[view.episode]; }
  function nAgents() { return data.agents.length; }
  function frames() { return ep().steps + 1; }
  function pose(e, t, i) { const k = (t * nAgents() + i) * 3; return [e.poses[k], e.poses[k + 1], e.poses[k + 2]]; }
  function state(e, t, i) { const d = e.state_size, k = (t * nAgents() + i) * d; return e.states.slice(k, k + d); }
  function inPlay(e, t, i) { return e.in_play[t * nAgents() + i] === 1; }
  function sensed(e, t, i) { return e.sensed[t * nAgents() + i] === 1; }
  function reward(e, s, i) { return e.rewards[s * nAgents() + i]; }
  function explored(e, s, i) { return e.explored[s * nAgents() + i] === 1; }
  function action(e, s, i) {
    if (e.continuous) { const k = (s * nAgents() + i) * 2; return [e.actions[k], e.actions[k + 1]]; }
    return e.actions[s * nAgents() + i];
  }
  function values(e, s, i) {
    const all = e.values[String(i)];
    if (!all) return null;
    const n = all.length / e.steps;
    return all.slice(s * n, (s + 1) * n);
  }
  function returnsUpTo(e, t, i) { let sum = 0; for (let s = 0; s < t; s++) sum += reward(e, s, i); return sum; }

  // ------------------------------------------------------------------ words

  function opponentWord(team) {
    const other = team === "pursuer" ? "evader" : "pursuer";
    const count = data.agents.filter((a) => a.team === other).length;
    return count > 1 ? (other === "evader" ? "an evader" : "a pursuer") : "the " + other;
  }

  function sensorWords(zs, team) {
    const s = data.sensor, who = opponentWord(team);
    // the bundled front sensors read 0 (binary) or a distance bin (range) with an opponent in view,
    // and their last value without one (sensors/front.py)
    if (s.kind === "binary") return zs === 0 ? "sees " + who : "does not see " + who;
    if (s.kind === "range") {
      return zs === s.values - 1 ? "sees no " + who.split(" ")[1] : `sees ${who} in distance bin ${zs + 1} of ${s.values - 1} (1 nearest)`;
    }
    return `sensor ${s.name} reads ${zs} (of ${s.values})`;
  }

  function trackerWords(zt, team) {
    const tr = data.tracker;
    if (!tr) return null;
    if (!tr.sectors) return `tracker ${tr.name} reads ${zt} (of ${tr.values})`;
    const sector = Math.floor(zt / 2), confident = zt % 2 === 1;
    const names = SECTOR_NAMES[tr.sectors];
    const where = names ? names[sector] : `in sector ${sector} of ${tr.sectors}`;
    return `believes ${opponentWord(team)} is ${where} (${confident ? "confident" : "not confident"})`;
  }

  function stateWords(st, team) {
    const tv = data.tracker ? data.tracker.values : 1;
    const z = st[3], zs = Math.floor(z / tv), zt = z % tv;
    const heading = data.headings[st[2]] || `bin ${st[2]}`;
    return { where: `cell (${st[0]}, ${st[1]}), heading ${heading}, ${sensorWords(zs, team)}`, tracker: trackerWords(zt, team) };
  }

  function fmt(v, decimals) {
    if (decimals !== undefined) return v.toFixed(decimals);
    if (Math.abs(v) >= 1000) return v.toFixed(0);
    if (Math.abs(v) >= 10) return v.toFixed(2);
    return v.toFixed(3);
  }

  // Enough decimals that the best value differs, as shown, from every other (a near tie shows
  // as one): at least 3, at most 6.
  function rowDecimals(vals) {
    const top = Math.max(...vals);
    const gaps = vals.map((v) => top - v).filter((g) => g > 0);
    if (!gaps.length) return 3;
    return Math.min(6, Math.max(3, Math.ceil(-Math.log10(Math.min(...gaps))) + 1));
  }

  // ------------------------------------------------------------------ the map

  let canvas, ctx, scale, top, background;

  function px(x, y) { return [x * scale, top + (data.map.height - y) * scale]; }

  function drawBackground() {
    const m = data.map;
    const off = document.createElement("canvas");
    off.width = canvas.width; off.height = canvas.height;
    const g = off.getContext("2d");
    g.fillStyle = "#fafaf7"; g.fillRect(0, 0, off.width, off.height);
    g.strokeStyle = COLOURS.grid; g.lineWidth = 1;
    for (let x = 0; x <= m.width; x++) { const [a, b] = px(x, 0), [c, d] = px(x, m.height); g.beginPath(); g.moveTo(a, b); g.lineTo(c, d); g.stroke(); }
    for (let y = 0; y <= m.height; y++) { const [a, b] = px(0, y), [c, d] = px(m.width, y); g.beginPath(); g.moveTo(a, b); g.lineTo(c, d); g.stroke(); }
    g.fillStyle = COLOURS.solid;
    for (let y = 0; y < m.height; y++) for (let x = 0; x < m.width; x++) {
      if (m.solid[y * m.width + x]) { const [a, b] = px(x, y + 1); g.fillRect(a, b, scale, scale); }
    }
    g.strokeStyle = COLOURS.wall; g.lineWidth = Math.max(2, scale * 0.1); g.lineCap = "round";
    for (let k = 0; k < m.walls.length; k += 4) {
      const [a, b] = px(m.walls[k], m.walls[k + 1]), [c, d] = px(m.walls[k + 2], m.walls[k + 3]);
      g.beginPath(); g.moveTo(a, b); g.lineTo(c, d); g.stroke();
    }
    background = off;
  }

  function fieldPolygon(p) {
    const f = data.field_of_view, walls = data.map.walls, rays = 61, points = [];
    for (let r = 0; r < rays; r++) {
      const angle = p[2] - f.angle / 2 + (f.angle * r) / (rays - 1);
      const dx = Math.cos(angle), dy = Math.sin(angle);
      let reach = f.range;
      if (f.occlusion) {
        for (let k = 0; k < walls.length; k += 4) {
          const ax = walls[k], ay = walls[k + 1], ex = walls[k + 2] - ax, ey = walls[k + 3] - ay;
          const denom = dx * ey - dy * ex;
          if (Math.abs(denom) < 1e-12) continue;
          const wx = ax - p[0], wy = ay - p[1];
          const t = (wx * ey - wy * ex) / denom, s = (wx * dy - wy * dx) / denom;
          if (t > 1e-9 && s >= 0 && s <= 1 && t < reach) reach = t;
        }
      }
      points.push([p[0] + dx * reach, p[1] + dy * reach]);
    }
    return f.angle < 2 * Math.PI - 1e-9 ? [[p[0], p[1]], ...points] : points;
  }

  function drawBelief(e, t) {
    const b = e.belief;
    if (!b || view.beliefOf < 0) return;
    const [n, r, w, h] = b.shape;
    const frame = Math.min(t, n - 1), base = b.offset + (frame * r + view.beliefOf) * w * h;
    const [cr, cg, cb] = COLOURS.belief;
    for (let x = 0; x < w; x++) for (let y = 0; y < h; y++) {
      const share = blob[base + x * h + y];
      if (!share) continue;
      ctx.fillStyle = `rgba(${cr},${cg},${cb},${(0.55 * share) / 255})`;
      const [a, c] = px(x, y + 1);
      ctx.fillRect(a, c, scale, scale);
    }
  }

  function drawEstimate(e, t) {
    if (!e.estimate || view.beliefOf !== 0) return;
    const n = e.estimate.length / 6, k = Math.min(t, n - 1) * 6;
    const [mx, my, a, b, , d] = e.estimate.slice(k, k + 6);
    // the two-sigma ellipse of the covariance [[a, b], [b, d]]
    const tr = (a + d) / 2, det = Math.sqrt(Math.max(0, ((a - d) * (a - d)) / 4 + b * b));
    const l1 = Math.max(0, tr + det), l2 = Math.max(0, tr - det);
    const angle = Math.atan2(l1 - a, b || 1e-12);
    const [cx, cy] = px(mx, my);
    ctx.strokeStyle = "rgb(148,0,211)"; ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.ellipse(cx, cy, Math.min(2 * Math.sqrt(l1) * scale, 1e4), Math.min(2 * Math.sqrt(l2) * scale, 1e4), -angle, 0, 2 * Math.PI);
    ctx.stroke();
  }

  function drawMap() {
    const e = ep(), t = view.t;
    ctx.drawImage(background, 0, 0);
    drawBelief(e, t);
    drawEstimate(e, t);
    for (let i = 0; i < nAgents(); i++) {
      if (!inPlay(e, t, i) && !(t === e.steps && e.captured)) continue;
      const poly = fieldPolygon(pose(e, t, i));
      ctx.fillStyle = data.agents[i].team === "pursuer" ? "rgba(214,39,40,0.12)" : "rgba(31,119,180,0.12)";
      ctx.beginPath();
      poly.forEach(([x, y], k) => { const [a, b] = px(x, y); if (k) ctx.lineTo(a, b); else ctx.moveTo(a, b); });
      ctx.closePath(); ctx.fill();
    }
    for (let i = 0; i < nAgents(); i++) {
      const colour = COLOURS[data.agents[i].team];
      ctx.strokeStyle = colour; ctx.lineWidth = Math.max(1.5, scale * 0.06);
      const first = Math.max(0, t - TRAIL);
      for (let s = first; s < t; s++) {
        const [x0, y0] = pose(e, s, i), [x1, y1] = pose(e, s + 1, i);
        ctx.globalAlpha = 0.15 + (0.6 * (s - first + 1)) / (t - first + 1);
        const [a, b] = px(x0, y0), [c, d] = px(x1, y1);
        ctx.beginPath(); ctx.moveTo(a, b); ctx.lineTo(c, d); ctx.stroke();
      }
      ctx.globalAlpha = 1;
    }
    for (let i = 0; i < nAgents(); i++) {
      const [x, y, theta] = pose(e, t, i), [cx, cy] = px(x, y);
      const radius = data.robot_radius * scale, colour = COLOURS[data.agents[i].team];
      const out = !inPlay(e, t, i);
      ctx.fillStyle = out ? "#bbbbbb" : colour;
      ctx.beginPath(); ctx.arc(cx, cy, radius, 0, 2 * Math.PI); ctx.fill();
      ctx.strokeStyle = "#ffffff"; ctx.lineWidth = Math.max(2, scale * 0.07);
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx + Math.cos(theta) * radius, cy - Math.sin(theta) * radius); ctx.stroke();
      if (out || (t === e.steps && e.captured && data.agents[i].team === "pursuer")) {
        ctx.strokeStyle = COLOURS.capture; ctx.lineWidth = 3;
        ctx.beginPath(); ctx.arc(cx, cy, radius * 1.5, 0, 2 * Math.PI); ctx.stroke();
      }
      ctx.fillStyle = "#222"; ctx.font = `${Math.max(10, Math.round(scale * 0.35))}px sans-serif`;
      const label = data.agents[i].name, width = ctx.measureText(label).width;
      // beside the robot, on its left where the right would leave the canvas
      const lx = cx + radius * 1.1 + width > canvas.width ? cx - radius * 1.1 - width : cx + radius * 1.1;
      ctx.fillText(label, Math.max(0, lx), Math.max(top + 12, cy - radius * 1.1));
    }
    ctx.fillStyle = "#fafaf7"; ctx.fillRect(0, 0, canvas.width, top);
    ctx.fillStyle = "#222"; ctx.font = `${Math.round(top * 0.55)}px sans-serif`;
    const end = t === e.steps ? (e.captured ? " · captured" : " · escaped") : "";
    ctx.fillText(`episode ${e.index} · step ${t} of ${e.steps}${end}`, 8, top * 0.72);
  }

  // ------------------------------------------------------------------ the agents' panels

  function buildPanels() {
    const root = document.getElementById("panels");
    root.replaceChildren();
    data.agents.forEach((a, i) => {
      const who = a.policy === "learned" ? `learned${a.learner ? " (" + a.learner + ")" : ""}` : a.policy;
      root.append(el("div", { class: `agent ${a.team}`, "data-agent": String(i), id: `agent-${i}` },
        el("h3", {}, el("span", { text: a.name }), el("span", { class: "policy", text: who })),
        el("p", { class: "where" }), el("p", { class: "tracker" }), el("p", { class: "raw" }),
        el("div", { class: "choice" }), el("p", { class: "reward" })));
    });
  }

  function bars(vals, labels, chosen, best) {
    // The bars span the row's own range, lowest to highest value, so that the small differences a
    // greedy choice turns on show; the zero line is drawn where zero falls inside that range.
    const lo = Math.min(...vals), hi = Math.max(...vals), span = hi - lo || 1;
    const grid = el("div", { class: "bars" });
    const decimals = rowDecimals(vals);
    vals.forEach((v, k) => {
      const isChosen = k === chosen;
      const name = el("span", { class: "name" + (isChosen ? " chosen" : "") + (best.includes(k) ? " best" : ""), text: labels[k] });
      const track = el("span", { class: "track" });
      const at = hi > lo ? 3 + ((v - lo) / span) * 97 : 100;  // the lowest value keeps a sliver
      track.append(el("span", { class: "fill" + (isChosen ? " chosen" : ""), style: `left:0;width:${at}%` }));
      if (lo < 0 && hi > 0) track.append(el("span", { class: "zero", style: `left:${3 + ((0 - lo) / span) * 97}%` }));
      const value = el("span", { class: "value bar" + (isChosen ? " chosen" : ""), "data-action": String(k), "data-value": String(v), text: fmt(v, decimals) });
      grid.append(name, track, value);
    });
    return grid;
  }

  function updatePanels() {
    const e = ep(), t = view.t, last = t === e.steps;
    data.agents.forEach((a, i) => {
      const panel = document.getElementById(`agent-${i}`);
      const st = state(e, t, i);
      const words = stateWords(st, a.team);
      panel.dataset.state = st.join(",");
      panel.querySelector(".where").textContent = inPlay(e, t, i) ? words.where : `captured: out of the game (${words.where})`;
      panel.querySelector(".tracker").textContent = words.tracker || "";
      panel.querySelector(".tracker").hidden = !words.tracker;
      panel.querySelector(".raw").textContent = `state (${st.join(", ")})` + (sensed(e, t, i) ? " · an opponent in view" : "");
      const choice = panel.querySelector(".choice");
      choice.replaceChildren();
      if (last) {
        choice.append(el("p", { class: "out", text: e.captured ? `The episode ended: captured in ${e.steps} steps.` : `The episode ended: ${e.steps} steps, not captured.` }));
      } else if (!inPlay(e, t, i)) {
        choice.append(el("p", { class: "out", text: "Out of the game: no action." }));
      } else {
        const act = action(e, t, i), vals = values(e, t, i), expl = explored(e, t, i);
        const head = el("p", {});
        if (e.continuous) {
          head.append(`command: linear ${fmt(act[0])}, angular ${fmt(act[1])}`);
        } else {
          head.append(el("span", { class: "chosen-action", text: `action: ${data.actions[act]}` }));
        }
        if (a.policy === "learned") head.append(el("span", { class: "badge" + (expl ? "" : " greedy"), text: expl ? "explored" : "greedy" }));
        choice.append(head);
        if (vals && vals.length === data.actions.length) {
          const top = Math.max(...vals), best = vals.map((v, k) => (v === top ? k : -1)).filter((k) => k >= 0);
          choice.append(el("p", { class: "help", text: `${a.values_label || "value"} of each action, the bars from the lowest to the highest (★ the greedy choice, bold the one taken)` }));
          choice.append(bars(vals, data.actions, e.continuous ? -1 : act, best));
        } else if (vals) {
          choice.append(el("p", { class: "help", text: a.values_label || "values" }));
          choice.append(bars(vals, vals.length === 2 ? ["linear", "angular"] : vals.map((_, k) => `output ${k}`), -1, []));
        } else if (a.policy === "learned") {
          choice.append(el("p", { class: "na", text: "values not available" }));
        } else {
          choice.append(el("p", { class: "na", text: `a scripted ${a.policy} policy: no values` }));
        }
      }
      const r = t > 0 ? reward(e, t - 1, i) : 0;
      panel.querySelector(".reward").textContent = `reward ${t > 0 ? fmt(r) : "—"} · return ${fmt(returnsUpTo(e, t, i))}`;
    });
  }

  // ------------------------------------------------------------------ timeline, plot, repeats

  function drawMarks() {
    const c = document.getElementById("marks"), g = c.getContext("2d"), e = ep();
    c.width = c.clientWidth || 600; c.height = 14;
    g.clearRect(0, 0, c.width, c.height);
    const n = frames();
    for (let t = 0; t < n; t++) {
      if (e.seen_before[t] < 0) continue;
      g.fillStyle = COLOURS.repeat;
      const x = n > 1 ? (t / (n - 1)) * (c.width - 1) : 0;
      g.fillRect(x, 2, Math.max(1, c.width / n), 10);
    }
  }

  function drawPlot() {
    const c = document.getElementById("plot"), g = c.getContext("2d"), e = ep();
    c.width = c.clientWidth || 600; c.height = 120;
    g.clearRect(0, 0, c.width, c.height);
    const n = frames(), series = [];
    let lo = 0, hi = 0;
    for (let i = 0; i < nAgents(); i++) {
      const line = [0];
      for (let s = 0; s < e.steps; s++) line.push(line[s] + reward(e, s, i));
      series.push(line); lo = Math.min(lo, ...line); hi = Math.max(hi, ...line);
    }
    const span = hi - lo || 1, X = (t) => 40 + (n > 1 ? (t / (n - 1)) * (c.width - 50) : 0), Y = (v) => 8 + (1 - (v - lo) / span) * (c.height - 24);
    g.strokeStyle = "#ccc"; g.beginPath(); g.moveTo(40, Y(0)); g.lineTo(c.width - 10, Y(0)); g.stroke();
    g.fillStyle = "#666"; g.font = "11px sans-serif";
    g.fillText(fmt(hi), 2, 14); g.fillText(fmt(lo), 2, c.height - 14); g.fillText("return", 2, c.height - 2);
    series.forEach((line, i) => {
      g.strokeStyle = COLOURS[data.agents[i].team]; g.lineWidth = 1.5; g.globalAlpha = i < 2 ? 1 : 0.6;
      g.beginPath(); line.forEach((v, t) => (t ? g.lineTo(X(t), Y(v)) : g.moveTo(X(t), Y(v)))); g.stroke();
    });
    g.globalAlpha = 1;
    g.strokeStyle = "#222"; g.beginPath(); g.moveTo(X(view.t), 4); g.lineTo(X(view.t), c.height - 12); g.stroke();
  }

  function updateRepeat() {
    const e = ep(), t = view.t, box = document.getElementById("repeat");
    box.replaceChildren();
    const before = e.seen_before[t];
    if (before < 0) return;
    const times = e.seen_times[t];
    box.append(`This state was also seen at step ${before}` + (times > 1 ? ` (${times} earlier steps in all)` : "") +
      ": every agent's cell, heading and readings were the same.");
    const go = el("button", { type: "button", id: "go-repeat", text: `go to step ${before}` });
    go.addEventListener("click", () => seek(before));
    box.append(go);
  }

  // ------------------------------------------------------------------ control

  function render() {
    document.getElementById("step").textContent = String(view.t);
    document.getElementById("total").textContent = String(ep().steps);
    const scrub = document.getElementById("scrubber");
    scrub.max = String(ep().steps); scrub.value = String(view.t);
    drawMap(); updatePanels(); updateRepeat(); drawPlot();
  }

  function seek(t) { view.t = Math.max(0, Math.min(ep().steps, t)); render(); }

  function setPlaying(on) {
    view.playing = on;
    document.getElementById("play").textContent = on ? "❚❚ pause" : "▶ play";
    document.getElementById("play").title = on ? "pause (space)" : "play (space)";
    if (view.timer) { clearInterval(view.timer); view.timer = null; }
    if (on) {
      if (view.t >= ep().steps) seek(0);
      view.timer = setInterval(() => {
        if (view.t >= ep().steps) { setPlaying(false); return; }
        seek(view.t + 1);
      }, 1000 / (BASE_FPS * view.speed));
    }
  }

  function chooseEpisode(k) {
    setPlaying(false);
    view.episode = k; view.t = 0;
    drawMarks(); render();
  }

  function build() {
    document.title = `replay: ${data.run}`;
    const s = data.settings;
    const picker = el("select", { id: "episode", "aria-label": "episode" });
    data.episodes.forEach((e, k) => picker.append(el("option", { value: String(k), text: `episode ${e.index}: ${e.captured ? "captured" : "escaped"}, ${e.steps} steps` })));
    picker.addEventListener("change", () => chooseEpisode(Number(picker.value)));
    const header = el("header", {}, el("h1", { text: `${data.run} · ${data.map.name}` }), picker,
      el("span", { class: "settings", text: `pursuer ${s.pursuer} · evader ${s.evader} · seed ${s.seed} · epsilon ${s.epsilon} · pick ${s.pick}` }));
    canvas = el("canvas", { id: "map", "aria-label": "the map" });
    const m = data.map;
    scale = CANVAS_SIDE / Math.max(m.width, m.height);
    top = Math.max(24, Math.round(CANVAS_SIDE / 22));
    canvas.width = Math.round(m.width * scale); canvas.height = Math.round(m.height * scale) + top;
    ctx = canvas.getContext("2d");
    const legend = el("div", { class: "legend" }, el("span", { text: "red: pursuers · blue: evaders · tinted: fields of view · orange ring: a capture" }));
    if (data.episodes.some((e) => e.belief)) {
      const who = el("select", { id: "belief-of", "aria-label": "belief shown" });
      data.agents.forEach((a, i) => who.append(el("option", { value: String(i), text: `belief of ${a.name}` })));
      who.append(el("option", { value: "-1", text: "no belief" }));
      who.addEventListener("change", () => { view.beliefOf = Number(who.value); render(); });
      legend.append(el("span", {}, "purple: ", who));
    }
    const main = el("main", {}, el("section", { class: "view" }, canvas, legend), el("aside", { id: "panels" }));
    const button = (id, text, title, fn) => { const b = el("button", { id, type: "button", title, text }); b.addEventListener("click", fn); return b; };
    const speed = el("select", { id: "speed", "aria-label": "speed" });
    for (const v of [0.25, 0.5, 1, 2, 4, 8]) speed.append(el("option", { value: String(v), text: `${v}x` }));
    speed.value = "1";
    speed.addEventListener("change", () => { view.speed = Number(speed.value); if (view.playing) setPlaying(true); });
    const scrub = el("input", { id: "scrubber", type: "range", min: "0", max: "0", value: "0", "aria-label": "timeline" });
    scrub.addEventListener("input", () => seek(Number(scrub.value)));
    const footer = el("footer", {},
      el("div", { class: "controls" },
        button("first", "|◀", "first step (Home)", () => seek(0)),
        button("back", "◀", "step back (left arrow)", () => seek(view.t - 1)),
        button("play", "▶ play", "play (space)", () => setPlaying(!view.playing)),
        button("forward", "▶", "step forward (right arrow)", () => seek(view.t + 1)),
        button("last", "▶|", "last step (End)", () => seek(ep().steps)),
        speed,
        el("span", { class: "counter" }, "step ", el("span", { id: "step", text: "0" }), " / ", el("span", { id: "total", text: "0" })),
        el("span", { class: "help", text: "space: play/pause · ← →: step · orange on the timeline: a state seen before" })),
      el("div", { class: "timeline" }, el("canvas", { id: "marks" }), scrub),
      el("div", { id: "repeat", role: "status" }),
      el("canvas", { id: "plot", "aria-label": "returns so far" }));
    document.body.append(header, main, footer);
    buildPanels();
    drawBackground();
    document.addEventListener("keydown", (event) => {
      if (event.target && event.target.tagName === "SELECT") return;
      if (event.key === " " || event.code === "Space") { event.preventDefault(); setPlaying(!view.playing); }
      else if (event.key === "ArrowRight") { event.preventDefault(); setPlaying(false); seek(view.t + 1); }
      else if (event.key === "ArrowLeft") { event.preventDefault(); setPlaying(false); seek(view.t - 1); }
      else if (event.key === "Home") { event.preventDefault(); seek(0); }
      else if (event.key === "End") { event.preventDefault(); seek(ep().steps); }
    });
    window.addEventListener("resize", () => { drawMarks(); drawPlot(); });
    chooseEpisode(0);
    document.body.dataset.ready = "1";
  }

  decode().then(([header, bytes]) => { data = header; blob = bytes; build(); }).catch((err) => {
    document.body.append(el("p", { id: "error", text: `This replay could not be read: ${err.message}` }));
    throw err;
  });
})();
