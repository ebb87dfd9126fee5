// speechface viewer (web/): the page's shared state (sf; on window.sf with ?test=1). The viewer's
// scripts, loaded in this order by index.html, share these names:
//   state.js (this), engine.js (which engine: serve or the page's own), client.js (the WebSocket to
//   serve, reconnects), capture.js (the microphone or a file into the engine), draw.js (the 2-D views,
//   bars and trace), avatar.js (the 3-D head, a dropped avatar, the call camera), app.js (the buttons).
// speechface viewer: microphone (or a WAV) -> AudioWorklet -> 60 Hz frames -> drawing. Two engines:
//   server: the worklet's audio over WS /stream to `speechface serve` (the page it hands out, or
//     ?server=ws://host:port);
//   wasm: the engine itself in the page's AudioWorklet (js/, WebAssembly), when the page comes from
//     any other web server, or with ?engine=wasm;
//   mic: ?source=mic watches `serve --mic`, the server's own microphone (WS /frames?source=mic): the page
//     sends nothing and needs no microphone of its own (OBS' browser source has none).
// Plain JS, no build step, nothing fetched from elsewhere. ?test=1 puts the state on window.sf, for the
// tests and benchmarks that read it (frames, round trips, errors); a page without it exposes nothing.
"use strict";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const lowLatency = params.get("low_latency") === "1";  // the low-latency preset, in the page or from serve
const sf = { frames: [], hello: null, rtts: [], errors: [], closes: [], frozen: false, render: null, reconnects: 0, streamIds: [] };
if (params.get("test") === "1") window.sf = sf;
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

function status(s) { $("status").textContent = s; }
