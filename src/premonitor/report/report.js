// premonitor replay report: draws the inline data; no network, no libraries.
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("report-data").textContent);
  const T = D.ticks.t.length;
  const O = D.obstacles.length;
  const H = D.horizons.length;
  const LEVEL_COLOURS = ["#d9d9d9", "#ffd600", "#ff9100", "#e53935"];
  const HORIZON_COLOURS = ["#c62828", "#ef6c00", "#1565c0", "#6a1b9a", "#2e7d32"];
  const LINE_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
                        "#ff7f0e", "#7f7f7f"];
  const state = { tick: 0, drawnTick: -1, draws: 0, playing: false, timer: null,
                  horizonsShown: D.horizons.map(() => true) };
  window.premonitorReport = state;          // read by tests and by users in the console

  const $ = (id) => document.getElementById(id);
  const slider = $("slider");
  const plan = $("plan");

  // ------------------------------------------------------------------ header and controls
  $("title").textContent = D.title;
  $("subtitle").textContent = `${D.track_name}: ${T} ticks, ${O} obstacles, predictor ${D.predictor}, ` +
    `horizons ${D.horizons.join(", ")} s, threshold ${D.threshold}`;
  slider.max = String(Math.max(0, T - 1));
  const boxes = $("horizon-boxes");
  D.horizons.forEach((h, i) => {
    const label = document.createElement("label");
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = true;
    box.addEventListener("change", () => { state.horizonsShown[i] = box.checked; draw(); });
    label.appendChild(box);
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = HORIZON_COLOURS[i % HORIZON_COLOURS.length];
    label.appendChild(sw);
    label.appendChild(document.createTextNode(`${h} s sets`));
    boxes.appendChild(label);
  });
  const tlHorizon = $("tl-horizon");
  D.horizons.forEach((h, i) => {
    const opt = document.createElement("option");
    opt.value = String(i);
    opt.textContent = `${h} s`;
    tlHorizon.appendChild(opt);
  });
  tlHorizon.value = String(H - 1);
  $("posterior-head").textContent = `posterior over the input: ${D.grid_label} (darker = more weight), mean in blue`;
  $("legend").innerHTML = "reach sets of the selected tick, opacity = posterior weight of their grid point; " +
    "obstacles coloured by alert level: " + D.levels.map((name, i) =>
      `<span class="swatch" style="background:${LEVEL_COLOURS[i]}"></span>${name}`).join("");

  // ------------------------------------------------------------------ plan view
  function bounds(points) {
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (const [x, y] of points) {
      if (x === null || y === null) continue;
      x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
    }
    return [x0, x1, y0, y1];
  }
  const allPoints = D.track.x.map((x, i) => [x, D.track.y[i]]);
  for (const o of D.obstacles) for (const v of o.vertices) allPoints.push(v);
  const whole = bounds(allPoints);

  function view(i) {
    if ($("follow").checked && D.ticks.x[i] !== null) {
      const r = 160;
      return [D.ticks.x[i] - r, D.ticks.x[i] + r, D.ticks.y[i] - r, D.ticks.y[i] + r];
    }
    return whole;
  }

  function transform(box) {
    const pad = 16, w = plan.width - 2 * pad, h = plan.height - 2 * pad;
    const sx = w / Math.max(1e-9, box[1] - box[0]), sy = h / Math.max(1e-9, box[3] - box[2]);
    const s = Math.min(sx, sy);
    const cx = (box[0] + box[1]) / 2, cy = (box[2] + box[3]) / 2;
    return { s, f: (x, y) => [plan.width / 2 + (x - cx) * s, plan.height / 2 - (y - cy) * s] };
  }

  function path(ctx, tf, verts) {
    ctx.beginPath();
    verts.forEach(([x, y], k) => {
      const [px, py] = tf.f(x, y);
      if (k === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
    });
    ctx.closePath();
  }

  function drawPlan(i) {
    const ctx = plan.getContext("2d");
    ctx.clearRect(0, 0, plan.width, plan.height);
    const tf = transform(view(i));
    // track: whole flight light, flown part darker
    ctx.lineWidth = 1;
    for (const [upto, colour] of [[D.track.x.length, "#bbb"], [i + 1, "#555"]]) {
      ctx.strokeStyle = colour;
      ctx.beginPath();
      let pen = false;
      for (let k = 0; k < upto; k++) {
        const x = D.track.x[k], y = D.track.y[k];
        if (x === null || y === null) { pen = false; continue; }
        const [px, py] = tf.f(x, y);
        if (pen) ctx.lineTo(px, py); else ctx.moveTo(px, py);
        pen = true;
      }
      ctx.stroke();
    }
    // reach sets of the tick, shaded by posterior weight
    const cell = D.ticks.cell[i];
    const weights = D.posterior[i];
    if (cell !== null && weights !== null && D.sets[String(cell)]) {
      const sets = D.sets[String(cell)];
      const x0 = D.ticks.x[i], y0 = D.ticks.y[i], c = Math.cos(D.ticks.heading[i]), s = Math.sin(D.ticks.heading[i]);
      for (let hi = H - 1; hi >= 0; hi--) {
        if (!state.horizonsShown[hi]) continue;
        ctx.fillStyle = HORIZON_COLOURS[hi % HORIZON_COLOURS.length];
        ctx.strokeStyle = HORIZON_COLOURS[hi % HORIZON_COLOURS.length];
        sets[hi].forEach((pieces, k) => {
          const w = weights[k];
          if (!(w > 1e-4)) return;
          for (const piece of pieces) {
            const world = piece.map(([bx, by]) => [x0 + c * bx - s * by, y0 + s * bx + c * by]);
            path(ctx, tf, world);
            ctx.globalAlpha = Math.min(0.45, 0.03 + 0.42 * w);
            ctx.fill();
            ctx.globalAlpha = Math.min(0.9, 0.1 + 0.8 * w);
            ctx.stroke();
          }
        });
      }
      ctx.globalAlpha = 1;
    }
    // obstacles by alert level
    D.obstacles.forEach((o, j) => {
      const level = D.ticks.alert[i][j];
      path(ctx, tf, o.vertices);
      ctx.fillStyle = LEVEL_COLOURS[level];
      ctx.fill();
      ctx.strokeStyle = "#333";
      ctx.lineWidth = level > 0 ? 2 : 1;
      ctx.stroke();
      const [px, py] = tf.f(o.vertices[0][0], o.vertices[0][1]);
      ctx.fillStyle = "#333";
      ctx.font = "10px sans-serif";
      ctx.fillText(o.name, px + 3, py - 3);
    });
    ctx.lineWidth = 1;
    // vehicle and its velocity
    if (D.ticks.x[i] !== null) {
      const [px, py] = tf.f(D.ticks.x[i], D.ticks.y[i]);
      const hd = D.ticks.heading[i] || 0;
      ctx.fillStyle = "#000";
      ctx.beginPath();
      ctx.arc(px, py, 4, 0, 2 * Math.PI);
      ctx.fill();
      ctx.strokeStyle = "#000";
      ctx.beginPath();
      ctx.moveTo(px, py);
      ctx.lineTo(px + 22 * Math.cos(hd), py - 22 * Math.sin(hd));
      ctx.stroke();
    }
    // scale bar
    const metres = niceScale(80 / tf.s);
    ctx.strokeStyle = "#000";
    ctx.beginPath();
    ctx.moveTo(12, plan.height - 12);
    ctx.lineTo(12 + metres * tf.s, plan.height - 12);
    ctx.stroke();
    ctx.fillStyle = "#000";
    ctx.font = "11px sans-serif";
    ctx.fillText(`${metres} m`, 14, plan.height - 16);
  }

  function niceScale(x) {
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [1, 2, 5, 10]) if (m * p >= x) return m * p;
    return 10 * p;
  }

  // ------------------------------------------------------------------ timelines
  const tMin = D.ticks.t.find((v) => v !== null) ?? 0;
  const tMax = [...D.ticks.t].reverse().find((v) => v !== null) ?? 1;
  const X0 = 48, X1 = 10;
  function tx(canvas, i) {
    const t = D.ticks.t[i] === null ? tMin : D.ticks.t[i];
    return X0 + (canvas.width - X0 - X1) * (t - tMin) / Math.max(1e-9, tMax - tMin);
  }
  function tickAt(canvas, px) {
    const t = tMin + (px - X0) / (canvas.width - X0 - X1) * (tMax - tMin);
    let best = 0, bestD = Infinity;
    D.ticks.t.forEach((v, i) => { if (v !== null && Math.abs(v - t) < bestD) { bestD = Math.abs(v - t); best = i; } });
    return best;
  }
  function axes(ctx, canvas, label) {
    ctx.strokeStyle = "#999";
    ctx.strokeRect(X0, 4, canvas.width - X0 - X1, canvas.height - 22);
    ctx.fillStyle = "#444";
    ctx.font = "10px sans-serif";
    for (let k = 0; k <= 5; k++) {
      const t = tMin + k * (tMax - tMin) / 5;
      const px = X0 + k * (canvas.width - X0 - X1) / 5;
      ctx.fillText(`${t.toFixed(0)} s`, px - 8, canvas.height - 6);
    }
    if (label) ctx.fillText(label, 2, 12);
  }
  const backgrounds = {};
  function drawProbabilityBackground() {
    const canvas = $("prob"), ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    axes(ctx, canvas, "p");
    const key = $("tl-question").value, hi = Number(tlHorizon.value);
    const plotH = canvas.height - 22;
    const y = (p) => 4 + plotH * (1 - p);
    ctx.setLineDash([4, 3]);
    ctx.strokeStyle = "#e53935";
    ctx.beginPath(); ctx.moveTo(X0, y(D.threshold)); ctx.lineTo(canvas.width - X1, y(D.threshold)); ctx.stroke();
    ctx.setLineDash([]);
    let colour = 0;
    for (let j = 0; j < O; j++) {
      let peak = 0;
      for (let i = 0; i < T; i++) { const p = D.ticks[key][i][hi][j]; if (p !== null && p > peak) peak = p; }
      if (peak < 1e-3) continue;
      ctx.strokeStyle = LINE_COLOURS[colour++ % LINE_COLOURS.length];
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < T; i++) {
        const p = D.ticks[key][i][hi][j];
        if (p === null) { pen = false; continue; }
        if (pen) ctx.lineTo(tx(canvas, i), y(p)); else ctx.moveTo(tx(canvas, i), y(p));
        pen = true;
      }
      ctx.stroke();
    }
    backgrounds.prob = ctx.getImageData(0, 0, canvas.width, canvas.height);
  }
  function drawAlertBackground() {
    const canvas = $("alerts"), ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const plotH = canvas.height - 22, row = plotH / Math.max(1, O);
    for (let j = 0; j < O; j++) {
      for (let i = 0; i < T; i++) {
        const level = D.ticks.alert[i][j];
        if (level === 0) continue;
        const xa = tx(canvas, i), xb = i + 1 < T ? tx(canvas, i + 1) : xa + 2;
        ctx.fillStyle = LEVEL_COLOURS[level];
        ctx.fillRect(xa, 4 + j * row, Math.max(1, xb - xa), Math.max(1, row - 1));
      }
    }
    axes(ctx, canvas, "");
    ctx.fillStyle = "#444";
    ctx.font = "9px sans-serif";
    if (row >= 8) D.obstacles.forEach((o, j) => ctx.fillText(o.name.slice(0, 7), 2, 4 + (j + 0.75) * row));
    backgrounds.alerts = ctx.getImageData(0, 0, canvas.width, canvas.height);
  }
  function drawPosteriorBackground() {
    const canvas = $("posterior"), ctx = canvas.getContext("2d");
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    const K = D.grid.length, plotH = canvas.height - 22, row = plotH / Math.max(1, K);
    for (let i = 0; i < T; i++) {
      const w = D.posterior[i];
      if (w === null) continue;
      const xa = tx(canvas, i), xb = i + 1 < T ? tx(canvas, i + 1) : xa + 2;
      let top = 0;
      for (const v of w) top = Math.max(top, v);
      for (let k = 0; k < K; k++) {
        const a = top > 0 ? w[k] / top : 0;
        if (a < 0.01) continue;
        ctx.fillStyle = `rgba(40, 40, 40, ${a.toFixed(3)})`;
        ctx.fillRect(xa, 4 + (K - 1 - k) * row, Math.max(1, xb - xa), row + 0.5);
      }
    }
    const lo = D.grid[0], hi = D.grid[K - 1];
    const y = (v) => 4 + plotH * (1 - (v - lo) / Math.max(1e-9, hi - lo));
    ctx.strokeStyle = "#1565c0";
    ctx.beginPath();
    let pen = false;
    for (let i = 0; i < T; i++) {
      const m = D.ticks.input_mean[i];
      if (m === null) { pen = false; continue; }
      if (pen) ctx.lineTo(tx(canvas, i), y(m)); else ctx.moveTo(tx(canvas, i), y(m));
      pen = true;
    }
    ctx.stroke();
    axes(ctx, canvas, "");
    ctx.fillStyle = "#444";
    ctx.font = "10px sans-serif";
    ctx.fillText(String(hi), 2, 12);
    ctx.fillText(String(lo), 2, plotH);
    backgrounds.posterior = ctx.getImageData(0, 0, canvas.width, canvas.height);
  }
  function drawCursor(id, i) {
    const canvas = $(id), ctx = canvas.getContext("2d");
    ctx.putImageData(backgrounds[id], 0, 0);
    const px = tx(canvas, i);
    ctx.strokeStyle = "#000";
    ctx.beginPath(); ctx.moveTo(px, 4); ctx.lineTo(px, canvas.height - 18); ctx.stroke();
  }

  // ------------------------------------------------------------------ side panel
  function drawSide(i) {
    const t = D.ticks.t[i];
    const mean = D.ticks.input_mean[i];
    $("tick-label").textContent = `tick ${i + 1} / ${T}, t = ${t === null ? "-" : t.toFixed(1)} s`;
    $("tick-info").textContent = `status ${D.ticks.status[i]}${D.ticks.reason[i] ? " (" + D.ticks.reason[i] + ")" : ""}\n` +
      `speed ${D.ticks.speed[i] === null ? "-" : D.ticks.speed[i].toFixed(1)} m/s, ` +
      `${D.grid_label} mean ${mean === null ? "-" : mean.toFixed(3)}`;
    const key = $("tl-question").value, hi = Number(tlHorizon.value);
    $("prob-head").textContent = `p ${D.horizons[hi]} s ${key === "probability" ? "at" : "within"}`;
    const body = document.querySelector("#obstacle-table tbody");
    body.innerHTML = "";
    const order = [...Array(O).keys()].sort((a, b) => D.ticks.alert[i][b] - D.ticks.alert[i][a]);
    for (const j of order.slice(0, 40)) {
      const level = D.ticks.alert[i][j];
      const p = D.ticks[key][i][hi][j];
      const ttv = D.ticks.time_to_violation[i][j];
      const tr = document.createElement("tr");
      tr.className = `level-${D.levels[level]}`;
      for (const text of [D.obstacles[j].name, D.levels[level], ttv === null ? "-" : ttv.toFixed(1),
                          p === null ? "null" : p.toFixed(3)]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      body.appendChild(tr);
    }
  }

  // ------------------------------------------------------------------ drawing and events
  function draw() {
    const i = state.tick;
    drawPlan(i);
    drawCursor("prob", i);
    drawCursor("alerts", i);
    drawCursor("posterior", i);
    drawSide(i);
    state.drawnTick = i;
    state.draws += 1;
    document.body.dataset.drawnTick = String(i);
  }
  function select(i) {
    state.tick = Math.max(0, Math.min(T - 1, i | 0));
    slider.value = String(state.tick);
    draw();
  }
  state.select = select;
  function setPlaying(on) {
    state.playing = on;
    $("play").innerHTML = on ? "&#10074;&#10074; pause" : "&#9654; play";
    if (state.timer !== null) { clearInterval(state.timer); state.timer = null; }
    if (on) {
      if (state.tick >= T - 1) select(0);
      const period = 1000 * D.h / Number($("speed").value);
      state.timer = setInterval(() => {
        if (state.tick >= T - 1) { setPlaying(false); return; }
        select(state.tick + 1);
      }, Math.max(15, period));
    }
  }
  $("play").addEventListener("click", () => setPlaying(!state.playing));
  $("speed").addEventListener("change", () => { if (state.playing) setPlaying(true); });
  slider.addEventListener("input", () => select(Number(slider.value)));
  $("follow").addEventListener("change", draw);
  for (const id of ["prob", "alerts", "posterior"]) {
    $(id).addEventListener("click", (ev) => {
      const rect = ev.target.getBoundingClientRect();
      select(tickAt(ev.target, (ev.clientX - rect.left) * ev.target.width / rect.width));
    });
  }
  for (const id of ["tl-horizon", "tl-question"]) {
    $(id).addEventListener("change", () => { drawProbabilityBackground(); draw(); });
  }
  document.addEventListener("keydown", (ev) => {
    if (ev.target.tagName === "SELECT" || ev.target.tagName === "INPUT") return;   // the slider moves itself
    if (ev.key === " ") { ev.preventDefault(); setPlaying(!state.playing); }
    if (ev.key === "ArrowRight") select(state.tick + 1);
    if (ev.key === "ArrowLeft") select(state.tick - 1);
  });

  drawProbabilityBackground();
  drawAlertBackground();
  drawPosteriorBackground();
  // open on the first tick with the highest alert level, the moment a reader wants to see first
  let start = 0, best = 0;
  for (let i = 0; i < T; i++) {
    const top = Math.max(0, ...D.ticks.alert[i]);
    if (top > best) { best = top; start = i; }
  }
  select(start);
})();
