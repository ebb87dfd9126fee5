// speechface viewer: which engine, and the in-page one (state.js lists the scripts).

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

