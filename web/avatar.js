// speechface viewer: the 3-D head, avatars, the call camera (state.js lists the scripts).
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
