// speechface viewer: the microphone or a file into the engine (state.js lists the scripts).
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

