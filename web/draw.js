// speechface viewer: drawing (state.js lists the scripts).
function columnIndices(points) {
  const at = (n) => points.indexOf(n);
  const vert = at("LL_z") >= 0 ? "z" : "y";
  return {
    threeD: vert === "z",
    ul: [at("UL_x"), at("UL_y"), at("UL_z")], ll: [at("LL_x"), at("LL_y"), at("LL_z")],
    lc: [at("LC_x"), at("LC_y"), at("LC_z")], rc: [at("RC_x"), at("RC_y"), at("RC_z")],
    tongue: ["TT", "TM", "TR", "TB", "TD", "T1", "T2", "T3", "T4"].filter((p) => at(p + "_x") >= 0)
      .map((p) => [at(p + "_x"), at(p + "_" + vert)]),
    vert: vert === "z" ? 2 : 1,
  };
}

function buildBars(hello) {
  const bars = $("bars");
  bars.innerHTML = "";
  const add = (name) => {
    const row = document.createElement("div");
    row.className = "row";
    row.innerHTML = `<span>${name}</span><div class="track"><div class="fill"></div></div><span class="val">0.00</span>`;
    row.dataset.name = name;
    bars.appendChild(row);
  };
  hello.blendshapes.forEach(add);
  if (hello.visemes.length) {
    const sep = document.createElement("div");
    sep.className = "sep";
    sep.textContent = "visemes";
    bars.appendChild(sep);
    hello.visemes.forEach(add);
  }
}
let anchor = null; // the first frame's lip centre: the drawing's origin, so motion shows

function drawFront(f, c) {
  const g = c.getContext("2d"), W = c.width, H = c.height;
  g.fillStyle = "#1d2027"; g.fillRect(0, 0, W, H);
  if (!idx || !idx.threeD || idx.lc[1] < 0) {
    g.fillStyle = "#8b9099"; g.font = "14px system-ui"; g.fillText("no lip corners in this model: see the side view", 20, H / 2);
    return;
  }
  const p = f.points_arr;
  const lat = (i) => p[i[1]], ver = (i) => p[i[2]];
  if (!anchor) anchor = { y: (lat(idx.lc) + lat(idx.rc)) / 2, z: (ver(idx.ul) + ver(idx.ll)) / 2 };
  const s = 4.2; // px per mm
  const X = (y) => W / 2 - (y - anchor.y) * s, Y = (z) => H / 2 - (z - anchor.z) * s;
  const L = [X(lat(idx.lc)), Y(ver(idx.lc))], R = [X(lat(idx.rc)), Y(ver(idx.rc))];
  const U = [X(lat(idx.ul)), Y(ver(idx.ul))], D = [X(lat(idx.ll)), Y(ver(idx.ll))];
  // outer lip contour through LC, UL, RC, LL (quadratic curves bowed outward)
  const bow = 0.55;
  const ctrl = (a, b, m) => [m[0] + (m[0] - (a[0] + b[0]) / 2) * bow, m[1] + (m[1] - (a[1] + b[1]) / 2) * bow];
  const cu = ctrl(L, R, U), cd = ctrl(L, R, D);
  g.beginPath(); g.moveTo(L[0], L[1]);
  g.quadraticCurveTo(cu[0], cu[1] - 10, R[0], R[1]);
  g.quadraticCurveTo(cd[0], cd[1] + 10, L[0], L[1]);
  g.closePath();
  const grad = g.createLinearGradient(0, U[1], 0, D[1]);
  grad.addColorStop(0, "#c2566c"); grad.addColorStop(0.5, "#a8445a"); grad.addColorStop(1, "#cf6479");
  g.fillStyle = grad; g.fill();
  g.lineWidth = 2; g.strokeStyle = "#e58a9b"; g.stroke();
  // inner opening: height from jawOpen, width from the corners narrowed by rounding
  const bs = f.blendshapes || {};
  const open = bs.jawOpen || 0, round = Math.max(bs.mouthPucker || 0, bs.mouthFunnel || 0);
  const cx = (L[0] + R[0]) / 2, cy = (U[1] + D[1]) / 2;
  const hw = Math.abs(R[0] - L[0]) * 0.42 * (1 - 0.45 * round), hh = Math.max(1.5, (D[1] - U[1]) * 0.42 * open);
  g.beginPath(); g.ellipse(cx, cy, hw, hh, 0, 0, 2 * Math.PI);
  g.fillStyle = "#2a0f16"; g.fill();
  if (open > 0.25) { // teeth
    g.save(); g.clip();
    g.fillStyle = "#ece7df"; g.fillRect(cx - hw, cy - hh, 2 * hw, Math.min(hh * 0.45, 9));
    g.restore();
  }
  for (const q of [L, R, U, D]) { g.beginPath(); g.arc(q[0], q[1], 3.5, 0, 2 * Math.PI); g.fillStyle = "#ffd9a8"; g.fill(); }
  g.fillStyle = "#8b9099"; g.font = "12px system-ui";
  g.fillText(`aperture ${f.aperture_mm != null ? f.aperture_mm.toFixed(1) : "-"} mm   jawOpen ${open.toFixed(2)}`, 12, H - 12);
}

function drawSide(f, c) {
  const g = c.getContext("2d"), W = c.width, H = c.height;
  g.fillStyle = "#1d2027"; g.fillRect(0, 0, W, H);
  if (!idx || idx.ul[0] < 0) return;
  const p = f.points_arr, v = idx.vert;
  const pts = [idx.ul, idx.ll].map((i) => [p[i[0]], p[i[v]]]);
  const tongue = idx.tongue.map((i) => [p[i[0]], p[i[1]]]);
  const all = pts.concat(tongue);
  if (!sf.sideAnchor) sf.sideAnchor = [all.reduce((a, q) => a + q[0], 0) / all.length, all.reduce((a, q) => a + q[1], 0) / all.length];
  const s = 2.6, A = sf.sideAnchor;
  const X = (x) => W / 2 + (x - A[0]) * s, Y = (z) => H / 2 - (z - A[1]) * s;
  if (tongue.length > 1) {
    g.beginPath(); tongue.forEach((q, k) => (k ? g.lineTo(X(q[0]), Y(q[1])) : g.moveTo(X(q[0]), Y(q[1]))));
    g.lineWidth = 7; g.lineCap = "round"; g.strokeStyle = "#d2738a"; g.stroke();
  }
  const [u, d] = pts;
  for (const [q, name] of [[u, "UL"], [d, "LL"]]) {
    g.beginPath(); g.ellipse(X(q[0]), Y(q[1]), 9, 6, 0, 0, 2 * Math.PI); g.fillStyle = "#c2566c"; g.fill();
    g.fillStyle = "#8b9099"; g.font = "11px system-ui"; g.fillText(name, X(q[0]) + 12, Y(q[1]) + 4);
  }
  g.fillStyle = "#8b9099"; g.font = "12px system-ui"; g.fillText("anterior \u2192", W - 80, H - 12);
  if (tongue.length) g.fillText("tongue", 12, H - 12);
}

function drawTrace(c) {
  const g = c.getContext("2d"), W = c.width, H = c.height;
  g.fillStyle = "#1d2027"; g.fillRect(0, 0, W, H);
  const fr = sf.frames.slice(-300);
  if (fr.length < 2) return;
  const ap = fr.map((f) => f.aperture_mm).filter((a) => a != null);
  let lo = Math.min(...ap), hi = Math.max(...ap);
  if (hi - lo < 4) { const m = (hi + lo) / 2; lo = m - 2; hi = m + 2; }
  const X = (k) => (k / 299) * (W - 10) + 5, Y = (a) => H - 10 - ((a - lo) / (hi - lo)) * (H - 20);
  g.fillStyle = "rgba(224,84,106,0.10)";
  fr.forEach((f, k) => { if (f.speech) g.fillRect(X(k), 0, (W - 10) / 299 + 1, H); });
  g.beginPath(); fr.forEach((f, k) => (k ? g.lineTo(X(k), Y(f.aperture_mm)) : g.moveTo(X(k), Y(f.aperture_mm))));
  g.lineWidth = 2; g.strokeStyle = "#e0546a"; g.stroke();
  g.fillStyle = "#8b9099"; g.font = "11px system-ui";
  g.fillText(hi.toFixed(1), 6, 12); g.fillText(lo.toFixed(1), 6, H - 2);
}

function updateBars(f) {
  for (const row of $("bars").querySelectorAll(".row")) {
    const n = row.dataset.name;
    const v = (f.blendshapes && f.blendshapes[n]) ?? (f.visemes && f.visemes[n]) ?? 0;
    row.querySelector(".fill").style.width = (100 * v).toFixed(1) + "%";
    row.querySelector(".val").textContent = v.toFixed(2);
  }
}

let applied = null; // the frame last put on the head
function render(f) {
  if (!f || !sf.hello) return;
  f.points_arr = f.points_arr || sf.hello.points.map((n) => f.points[n]);
  if (head) {
    if (f !== applied) { head.apply(f); captureFrame(); }
    else head.draw();
    applied = f;
  }
  if (!$("tab-diagrams").hidden) { drawFront(f, $("front")); drawSide(f, $("side")); }
  drawTrace($("trace"));
  updateBars(f);
  $("nframes").textContent = sf.frames.length;
  if (sf.rtts.length) {
    const r = sf.rtts.slice(-120).sort((a, b) => a - b);
    $("rtt").textContent = `${r[Math.floor(r.length / 2)].toFixed(0)} ms median, ${r[Math.floor(r.length * 0.99)].toFixed(0)} ms p99`;
  }
}

sf.render = (i) => { sf.frozen = true; render(sf.frames[i]); return sf.frames[i].frame; };

// Draws the latest frame; those received since the last draw and never drawn are counted as skipped.
function drawLatest() {
  const f = sf.frames[sf.frames.length - 1];
  render(f);
  if (f.seq === undefined || f.seq <= lastDrawnSeq) return;
  const st = sf.stats;
  st.skipped += f.seq - lastDrawnSeq - 1;
  st.drawn++;
  lastDrawnSeq = st.lastDrawn = f.seq;
  st.pageLagMs.push(performance.now() - f.rx_ms + (f.emit_wait_ms || 0));
  if (st.pageLagMs.length > LAG_KEPT) st.pageLagMs.shift();
}

function loop() {
  if (!sf.frozen && sf.frames.length) drawLatest();
  else if (head && !sf.frozen) head.draw(); // the idle blink before any frame
  requestAnimationFrame(loop);
}

