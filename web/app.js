// speechface viewer: microphone (or a WAV) -> AudioWorklet -> 60 Hz frames -> drawing. Two engines:
//   server: the worklet's audio over WS /stream to `speechface serve` (the page it hands out, or
//     ?server=ws://host:port);
//   wasm: the engine itself in the page's AudioWorklet (js/, WebAssembly), when the page comes from
//     any other web server, or with ?engine=wasm;
//   mic: ?source=mic watches `serve --mic`, the server's own microphone (WS /frames?source=mic): the page
//     sends nothing and needs no microphone of its own (OBS' browser source has none).
// Plain JS, no build step, nothing fetched from elsewhere. Test hooks live on window.sf.
"use strict";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const lowLatency = params.get("low_latency") === "1";  // the low-latency preset, in the page or from serve
const sf = (window.sf = { frames: [], hello: null, rtts: [], errors: [], closes: [], frozen: false, render: null, reconnects: 0, streamIds: [] });
const MAX_FRAMES = 36000; // 10 minutes kept for the trace and the tests
// What became of the frames. Every frame received is drawn or counted as skipped (a newer one arrived
// before the next animation frame: a page drawing at 25 Hz skips about every other 60 Hz frame), so
// drawn + skipped = lastDrawn + 1 (the count of frames up to the last drawn, in arrival order); those
// after it wait for the next draw. gaps: frame indices missing from the received sequence; outOfOrder:
// an index not above the last. pageLagMs: per drawn frame, from its emission (in the page: the
// context's clock at its arrival against the quantum that emitted it, 20-30 ms in headless Chromium,
// where the audio thread renders ahead) to the end of its draw (the wait for an animation frame + the
// draw), the last 300.
const LAG_KEPT = 300;
sf.stats = { received: 0, drawn: 0, skipped: 0, lastDrawn: -1, gaps: 0, outOfOrder: 0, pageLagMs: [] };
let lastIndex = -1, lastDrawnSeq = -1;
function resetStats() {
  Object.assign(sf.stats, { received: 0, drawn: 0, skipped: 0, lastDrawn: -1, gaps: 0, outOfOrder: 0, pageLagMs: [] });
  lastIndex = -1; lastDrawnSeq = -1;
}

let ctx = null, node = null, micStream = null, micSource = null, fileSource = null, ws = null;
let head = null; // the 3-D head (head.js, three.js from web/vendor/), once loaded
let stopped = false, reconnectMs = 0; // Stop pressed; the next reconnect's backoff
let pending = [], pendingN = 0, sentSamples = 0;
const sendLog = []; // [sample index at the end of a message, performance.now() when sent]
let idx = null; // column indices of the points
let engine = null, inPage = null; // "server" | "wasm"; the in-page engine (Speechface) once loaded

// serve answers /healthz; any other server (a static one) does not: then the page runs the engine.
async function chooseEngine() {
  if (params.get("engine")) return params.get("engine");
  if (params.get("server")) return "server";
  try {
    const r = await fetch("/healthz", { cache: "no-store" });
    return r.ok ? "server" : "wasm";
  } catch (e) {
    return "wasm";
  }
}

// The in-page engine's node, frames reshaped as serve's JSON frames (docs/PROTOCOL.md).
async function setupInPage() {
  if (!inPage) {
    const { Speechface } = await import(params.get("js") || "../js/src/index.js");
    inPage = await Speechface.create({ lowLatency });
  }
  // ?record_s=N keeps the first N s the node received (sf.recorded(): base64 float32), so a check can
  // run the native engine on exactly that audio.
  node = await inPage.createNode(ctx, { recordSeconds: Number(params.get("record_s") || 0) });
  sf.recorded = async () => {
    const b = new Uint8Array((await node.recorded()).buffer);
    let s = "";
    for (let i = 0; i < b.length; i += 0x8000) s += String.fromCharCode.apply(null, b.subarray(i, i + 0x8000));
    return btoa(s);
  };
  const names = (set, from, to) => Array.from({ length: to - from }, (_, i) => inPage.core.controlName(from + i, set));
  sf.hello = { points: inPage.coordNames, blendshapes: names("arkit", 0, 12), visemes: names("vrm1", 12, 17),
               latency_budget_ms: node.latencyBudgetMs, model: inPage.modelName + " (in the page)" };
  idx = columnIndices(sf.hello.points);
  buildBars(sf.hello);
  const b = node.budgetMs;
  $("budget").textContent = `${b.engine.toFixed(1)} ms engine + ${b.quantum.toFixed(1)} quantum + ${b.baseLatency.toFixed(1)} input (in the page)`;
  $("model").textContent = sf.hello.model;
  $("rate").textContent = ctx.sampleRate + " Hz";
  $("rtt").textContent = "none: no network";
  status("in-page engine (WebAssembly)");
  sf.engine = "wasm";
  node.onframe = (f) => onFrame({
    // the message's wait, in the context's clock: now against the end of the quantum that emitted it
    emit_wait_ms: Math.max(0, 1000 * (ctx.currentTime - f.emitContextTime)),
    frame: f.index, pose_time_s: f.poseTime, aperture_mm: f.aperture_mm, energy_db: f.energy_db, speech: f.speech,
    points: Object.fromEntries(sf.hello.points.map((n, i) => [n, f.points[i]])), blendshapes: f.blendshapes, visemes: f.visemes,
  });
}

function status(s) { $("status").textContent = s; }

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

// WS /stream with the page's audio at rate, or with rate null, ?source=mic: WS /frames?source=mic, the
// frames of the server's own microphone (nothing is sent).
// The binary frames' reader: the JS package's (js/src/frames.js, copied by scripts/web-deps.sh).
const framesModule = import("./vendor/speechface-frames.js");

async function connect(rate) {
  const { decodeFrames } = await framesModule;
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const token = params.get("token") ? "token=" + encodeURIComponent(params.get("token")) : "";
  const base = params.get("server") || `${proto}://${location.host}`;
  const mic = rate === null;
  ws = new WebSocket(mic ? `${base}/frames?source=mic${token ? "&" + token : ""}` : `${base}/stream${token ? "?" + token : ""}`);
  sf.engine = mic ? "mic" : "server";
  ws.binaryType = "arraybuffer";
  ws.onopen = () => {
    // Binary frames (decodeFrames): a quarter of JSON's bytes, and no JSON to parse 60 times a second.
    if (!mic) ws.send(JSON.stringify({ sample_rate: rate, format: "f32le", channels: 1, controls: "arkit", low_latency: lowLatency, frames: "binary" }));
    status(mic ? "watching the server's microphone" : "streaming");
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") {
      if (sf.hello) for (const f of decodeFrames(ev.data, sf.hello)) onFrame(f);
      return;
    }
    const m = JSON.parse(ev.data);
    if (m.hello) {
      sf.hello = m.hello;
      reconnectMs = 0;
      lastIndex = -1;  // a new stream (a reconnect) counts its frames from 0
      sf.streamIds.push(m.hello.stream_id || m.hello.source);
      idx = columnIndices(m.hello.points);
      buildBars(m.hello);
      $("budget").textContent = m.hello.latency_budget_ms.toFixed(1) + (mic ? " ms (the server's microphone)" : " ms");
      $("model").textContent = m.hello.model;
      $("rate").textContent = mic ? "the server's microphone" : rate + " Hz";
      if (mic) $("rtt").textContent = "none: nothing sent";
      flushAudio(false);  // the audio that waited for the hello
    } else if (m.frame !== undefined) {
      onFrame(m);
    } else if (m.error) {
      sf.errors.push(m.error);
      status("error: " + m.error);
    } else if (m.end) {
      status(`done: ${m.end.frames} frames`);
    }
  };
  ws.onclose = (ev) => {
    sf.closes.push(ev.code);
    // 1001 (a replica draining) and 1006 (one gone): connect again, with backoff, and go on; behind a
    // load balancer that reaches another replica, whose hello carries a new stream_id.
    if ((ev.code === 1001 || ev.code === 1006) && !stopped && (mic || node)) {
      reconnectMs = Math.min(2000, reconnectMs ? 2 * reconnectMs : 100);
      sf.reconnects++;
      status(`closed (${ev.code}): reconnecting in ${reconnectMs} ms`);
      sf.hello = null;
      setTimeout(() => { if (stopped) return; pending = []; pendingN = 0; sentSamples = 0; sendLog.length = 0; connect(rate); }, reconnectMs);
      return;
    }
    if (!String($("status").textContent).startsWith("error") && !String($("status").textContent).startsWith("done"))
      status(`closed (${ev.code}${ev.reason ? ": " + ev.reason : ""})`);
  };
}

function watchServerMic() { stopped = false; connect(null); $("start").disabled = true; }

function onFrame(f) {
  const now = performance.now();
  const st = sf.stats;
  if (lastIndex >= 0) { if (f.frame <= lastIndex) st.outOfOrder++; else st.gaps += f.frame - lastIndex - 1; }
  lastIndex = f.frame;
  f.seq = st.received++; f.rx_ms = now;
  if (!ctx) { sf.frames.push(f); if (sf.frames.length > MAX_FRAMES) sf.frames.shift(); return; }  // ?source=mic: no audio here
  // Round trip: when the audio at this pose's time was sent, to now.
  const sample = f.pose_time_s * ctx.sampleRate;
  while (sendLog.length > 1 && sendLog[1][0] < sample) sendLog.shift();
  if (sendLog.length && sendLog[0][0] >= sample) sf.rtts.push(now - sendLog[0][1]);
  else if (sendLog.length > 1) sf.rtts.push(now - sendLog[1][1]);
  if (sf.rtts.length > 600) sf.rtts.shift();
  sf.frames.push(f);
  if (sf.frames.length > MAX_FRAMES) sf.frames.shift();
}

function flushAudio(force) {
  if (!ws || ws.readyState !== WebSocket.OPEN || !sf.hello) return;
  if (pendingN < 960 && !force) return; // ~20 ms at 48 kHz per message
  const buf = new Float32Array(pendingN);
  let o = 0;
  for (const p of pending) { buf.set(p, o); o += p.length; }
  pending = []; pendingN = 0;
  if (params.get("keepaudio") === "1") (sf.sent = sf.sent || []).push(Array.from(buf));
  ws.send(buf.buffer);
  sentSamples += buf.length;
  sendLog.push([sentSamples, performance.now()]);
  if (sendLog.length > 2000) sendLog.shift();
}

async function setupAudio() {
  stopped = false;
  if (!ctx) {
    // The device's own rate (the server resamples, as for any microphone); ?rate=R asks the browser
    // to resample to R first (Chromium's chain to 16 kHz measured r 0.79 against 0.9+ at 48 kHz).
    const want = Number(params.get("rate") || 0);
    try { ctx = want ? new AudioContext({ sampleRate: want }) : new AudioContext(); } catch (e) { ctx = new AudioContext(); }
    engine = engine || (await chooseEngine());
    if (engine === "server") await ctx.audioWorklet.addModule("worklet.js");
  }
  if (ctx.state === "suspended") await ctx.resume();
  sf.frames.length = 0;
  resetStats();
  if (engine === "wasm") return setupInPage();
  node = new AudioWorkletNode(ctx, "speechface-capture");
  node.port.onmessage = (ev) => {
    // Before the first hello the audio waits (up to 2 s), so the stream starts with the first words;
    // while reconnecting the gap's audio is lost and the stream goes on with the live audio.
    if (!sf.hello && (sf.reconnects > 0 || pendingN >= 2 * ctx.sampleRate)) return;
    pending.push(ev.data); pendingN += ev.data.length; flushAudio(false);
  };
  sentSamples = 0; sendLog.length = 0; sf.frames.length = 0;
  connect(ctx.sampleRate);
}

// The engine (or the server's stream) first, then the microphone: what it hears from its first moment
// reaches the engine (the other order lost the time the engine took to load: 0.5-1 s of speech).
async function startMic() {
  try {
    await setupAudio();
    micStream = await navigator.mediaDevices.getUserMedia({
      audio: { echoCancellation: false, noiseSuppression: false, autoGainControl: false, channelCount: 1 },
    });
    micSource = ctx.createMediaStreamSource(micStream);
    micSource.connect(node);
    $("start").disabled = true; $("stop").disabled = false; $("camera").disabled = false;
  } catch (e) {
    stop();
    sf.errors.push(String(e));
    status("microphone: " + e.message);
  }
}

async function playFile(file) {
  stop();
  await setupAudio();
  const audio = await ctx.decodeAudioData(await file.arrayBuffer());
  fileSource = ctx.createBufferSource();
  fileSource.buffer = audio;
  fileSource.connect(node);
  fileSource.connect(ctx.destination);
  fileSource.onended = () => { flushAudio(true); if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ end: true })); };
  fileSource.start();
  $("stop").disabled = false; $("camera").disabled = false;
}

function stop() {
  stopped = true;
  if (micStream) { micStream.getTracks().forEach((t) => t.stop()); micStream = null; micSource = null; }
  if (fileSource) { try { fileSource.stop(); } catch (e) {} fileSource = null; }
  if (node) { node.disconnect(); node = null; }
  if (ws && ws.readyState === WebSocket.OPEN) { flushAudio(true); ws.send(JSON.stringify({ end: true })); }
  $("start").disabled = false; $("stop").disabled = true;
}

// ---------------------------------------------------------------- drawing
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

// ---------------------------------------------------------------- the 3-D head, avatars, the call camera
async function setupHead() {
  try {
    const m = await import("./head.js");
    head = sf.head = new m.HeadView($("head"), { transparent: params.get("transparent") === "1" });
    if (params.get("view") === "three-quarter") head.setView("three-quarter");
    $("head-status").textContent = "three.js head, 12 ARKit morph targets";
  } catch (e) {
    $("head-status").textContent = "3-D head unavailable (" + e.message + "): run scripts/web-deps.sh";
    console.warn("speechface: the 3-D head did not load:", e);
  }
}

// A dropped or picked .vrm / .glb: every name it has, the ones driven, the ones missing.
async function loadAvatarFile(file) {
  if (!head) return;
  try {
    const r = await head.loadAvatar(await file.arrayBuffer(), file.name);
    sf.avatar = r;
    $("avatar-report").textContent = `${file.name}: drives ${r.summary}` + (r.missing.length ? `; missing: ${r.missing.join(", ")}` : "");
  } catch (e) {
    sf.avatar = { error: String(e.message || e) };
    $("avatar-report").textContent = `${file.name}: not a loadable .vrm or .glb (${e.message || e})`;
  }
}

// The head as a camera for a web call: the canvas' frames and the microphone delayed by what the
// face lags the voice at the far end: the engine's lag (in the page its budget; through serve the
// measured round trip, which holds the budget, the network and the batching), plus what this page adds
// from a frame's emission to its draw (measured: the median pageLagMs, tens of ms, more on a slow
// page), less one audio packet: WebRTC sends the voice in 20 ms Opus packets (its default ptime)
// and the far end buffers one before it plays, where a video frame leaves when drawn (docs/VIEWER.md:
// the offsets measured at the far end). ?av_delay_ms=N sets it.
const AUDIO_PACKET_MS = 20;
const median = (xs) => { const r = xs.slice().sort((a, b) => a - b); return r.length ? r[r.length >> 1] : 0; };
function avDelayMs() {
  if (params.get("av_delay_ms") !== null) return Number(params.get("av_delay_ms"));
  let lag = sf.hello ? sf.hello.latency_budget_ms : 0;
  if (sf.engine === "wasm" && node && node.budgetMs) lag = node.budgetMs.engine + node.budgetMs.quantum;
  else if (sf.rtts.length) lag = median(sf.rtts.slice(-300));
  sf.avLag = { engineMs: lag, pageMs: median(sf.stats.pageLagMs), packetMs: AUDIO_PACKET_MS };
  return Math.max(0, lag + sf.avLag.pageMs - AUDIO_PACKET_MS);
}

const CAMERA_FPS = 30;
let lastCaptureMs = -1e9;
function captureFrame() {
  const t = performance.now();
  if (!sf.cameraTrack || t - lastCaptureMs < 1000 / CAMERA_FPS - 8) return;  // 8 ms slack: a 60 Hz display gives 30 fps
  lastCaptureMs = t;
  sf.cameraTrack.requestFrame();
}

sf.camera = () => {
  const source = micSource || fileSource;
  if (!source || !ctx) throw new Error("start the microphone or a WAV first");
  const delay = ctx.createDelay(2.0);
  sf.avDelayMs = avDelayMs();
  sf.ctxLatency = [ctx.baseLatency, ctx.outputLatency];
  delay.delayTime.value = sf.avDelayMs / 1000;
  const dest = ctx.createMediaStreamDestination();
  source.connect(delay).connect(dest);
  // Frames on demand, right after a new pose is drawn, at most CAMERA_FPS a second: captureStream(30)'s
  // own timer samples the canvas up to a frame after the pose was drawn.
  const video = $("head").captureStream(0).getVideoTracks()[0];
  sf.cameraTrack = video;
  return new MediaStream([video, dest.stream.getAudioTracks()[0]]);
};

async function previewCall() {
  const { loopbackCall } = await import("./call.js");
  const call = await loopbackCall(sf.camera());
  const v = $("call-preview");
  v.hidden = false; v.srcObject = call.remote; v.play();
  $("head-status").textContent = `call preview: the far end of a local WebRTC call (audio delayed ${sf.avDelayMs.toFixed(0)} ms)`;
}

for (const b of document.querySelectorAll(".tab"))
  b.onclick = () => {
    for (const o of document.querySelectorAll(".tab")) o.classList.toggle("on", o === b);
    $("tab-head").hidden = b.dataset.tab !== "head";
    $("tab-diagrams").hidden = b.dataset.tab !== "diagrams";
  };
$("view-front").onclick = () => head && head.setView("front");
$("view-3q").onclick = () => head && head.setView("three-quarter");
$("own-head").onclick = () => { if (head) { sf.avatar = head.useOwn(); $("avatar-report").textContent = "speechface head: 12 of 12 names"; } };
$("avatar").onchange = (e) => { if (e.target.files[0]) loadAvatarFile(e.target.files[0]); };
$("head").addEventListener("dragover", (e) => { e.preventDefault(); $("head").classList.add("drop"); });
$("head").addEventListener("dragleave", () => $("head").classList.remove("drop"));
$("head").addEventListener("drop", (e) => {
  e.preventDefault(); $("head").classList.remove("drop");
  if (e.dataTransfer.files[0]) loadAvatarFile(e.dataTransfer.files[0]);
});
$("camera").onclick = () => previewCall().catch((e) => { sf.errors.push(String(e)); status("call preview: " + e.message); });
if (params.get("transparent") === "1") document.body.classList.add("transparent");
sf.headReady = setupHead();

const fromServerMic = params.get("source") === "mic";
$("start").onclick = fromServerMic ? watchServerMic : startMic;
if (fromServerMic) $("start").textContent = "Watch the server's microphone";
$("stop").onclick = stop;
$("file").onchange = (e) => { if (e.target.files[0]) playFile(e.target.files[0]); };
requestAnimationFrame(loop);
if (params.get("autostart") === "1") sf.headReady.then(fromServerMic ? watchServerMic : startMic);
