// speechface viewer: the WebSocket client of `speechface serve` and its reconnects (state.js lists the scripts).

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

