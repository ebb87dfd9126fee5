// The wasm build in Node, against the native C API on the same samples: a STEM-E2VA dev utterance
// resampled by sox to 16, 44.1 and 48 kHz (float32), through js/src/core.js's analyze() and through
// the native capi_frames; at 48 kHz also the low-latency preset. Same frame count; points within 1e-3 mm; controls within 1e-4; aperture
// r >= 0.9999. Then the JS API's errors (a bad model, a bad rate) are named, never a crash.
//   node test_node.mjs CAPI_FRAMES DATA_DIR REPO_DIR
// Exit 77 (skip) when js/dist/speechface.wasm is missing, except under CI=true (then it fails).
import { spawnSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";

const [capiFrames, dataDir, repo] = process.argv.slice(2);
const dist = path.join(repo, "js", "dist");
const { Core, Stream, analyze, SpeechfaceError } = await import(path.join(repo, "js", "src", "core.js"));
const ci = process.env.CI === "true";
const wav = path.join(dataDir, "stem-e2va", "audio", "CXYFNE11.wav");
for (const [what, file] of [["the wasm build (bash scripts/build-wasm.sh)", path.join(dist, "speechface.wasm")], ["the data", wav]]) {
  if (!fs.existsSync(file)) {
    console.error(`test_node: ${file} is missing: ${what}`);
    process.exit(ci ? 1 : 77);
  }
}

let failures = 0;
const check = (ok, msg) => {
  if (!ok) { failures++; console.error("FAIL " + msg); }
};

const core = await Core.create(fs.readFileSync(path.join(dist, "speechface.wasm")));
const model = core.loadModel(fs.readFileSync(path.join(dist, "stem-pooled.sfm")), "stem-pooled.sfm");
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), "sf-wasm-"));

function corr(a, b) {
  const n = a.length, ma = a.reduce((s, v) => s + v, 0) / n, mb = b.reduce((s, v) => s + v, 0) / n;
  let sab = 0, saa = 0, sbb = 0;
  for (let i = 0; i < n; i++) { sab += (a[i] - ma) * (b[i] - mb); saa += (a[i] - ma) ** 2; sbb += (b[i] - mb) ** 2; }
  return sab / Math.sqrt(saa * sbb);
}

// The low-latency preset: the page loads the 20 ms twin itself (no embedded models in wasm); the
// native built-in handle swaps to its own embedded copy. The same frames either way.
const twin = core.loadModel(fs.readFileSync(path.join(dist, "stem-pooled-20ms.sfm")), "stem-pooled-20ms.sfm");
for (const [rate, lowLatency] of [[16000, false], [44100, false], [48000, false], [48000, true]]) {
  const model_ = lowLatency ? twin : model, tag = lowLatency ? `${rate} Hz lowLatency` : `${rate} Hz`;
  const raw = path.join(tmp, `in-${rate}.f32`);
  const sox = spawnSync("sox", [wav, "-t", "f32", "-e", "floating-point", "-c", "1", "-r", String(rate), raw]);
  check(sox.status === 0, `sox to ${rate} Hz: ${sox.stderr}`);
  const bytes = fs.readFileSync(raw);
  const samples = new Float32Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 4);
  const native = spawnSync(capiFrames, [String(rate), ...(lowLatency ? ["--low-latency"] : [])], { input: bytes, maxBuffer: 1 << 28 });
  check(native.status === 0, `capi_frames ${tag}: ${native.stderr}`);
  const nat = native.stdout.toString().trim().split("\n").map((l) => l.split(" ").map(Number));
  const t0 = performance.now();
  const frames = analyze(model_, samples, rate, { lowLatency });
  const ms = performance.now() - t0;
  check(frames.length === nat.length, `${tag}: ${frames.length} wasm frames, ${nat.length} native`);
  const n = Math.min(frames.length, nat.length), nc = model_.coordNames.length;
  let dPoint = 0, dControl = 0, dIndex = 0;
  for (let i = 0; i < n; i++) {
    const f = frames[i], g = nat[i];
    dIndex = Math.max(dIndex, Math.abs(f.index - g[0]));
    for (let k = 0; k < nc; k++) dPoint = Math.max(dPoint, Math.abs(f.points[k] - g[2 + k]));
    const c = [...Object.values(f.blendshapes), ...Object.values(f.visemes)];
    for (let k = 0; k < c.length; k++) dControl = Math.max(dControl, Math.abs(c[k] - g[2 + nc + k]));
  }
  const r = corr(frames.slice(0, n).map((f) => f.aperture_mm), nat.slice(0, n).map((g) => g[1]));
  console.log(`wasm-vs-native rate=${rate}${lowLatency ? " low_latency" : ""} frames=${frames.length} native_frames=${nat.length} max_point_diff_mm=${dPoint.toExponential(2)} ` +
              `max_control_diff=${dControl.toExponential(2)} aperture_r=${r.toFixed(6)} wasm_ms=${ms.toFixed(1)} audio_s=${(samples.length / rate).toFixed(2)}`);
  check(dIndex === 0, `${tag}: frame indices differ`);
  check(dPoint <= 1e-3, `${tag}: points differ by ${dPoint} mm (> 1e-3)`);
  check(dControl <= 1e-4, `${tag}: controls differ by ${dControl} (> 1e-4)`);
  check(r >= 0.9999, `${tag}: aperture r ${r} < 0.9999`);
  if (lowLatency) {  // and it is the preset: one frame of smoother delay, a 20 ms window
    const budget = (m, o) => { const st = new Stream(m, rate, o), b = st.latencyBudgetMs; st.destroy(); return b; };
    const d = budget(model, {}) - budget(twin, { lowLatency: true });
    console.log(`low_latency budget_saving_ms=${d.toFixed(2)}`);
    check(Math.abs(d - (1000 / 60 + 5)) < 1.5, `${tag}: the budget is ${d} ms below the default's, not 21.7`);
  }
}

// Errors are named on the caller's side, with the C API's codes.
const expectError = (fn, code, text, what) => {
  try { fn(); check(false, `${what}: no error`); } catch (e) {
    check(e instanceof SpeechfaceError && e.code === code && e.message.includes(text), `${what}: got ${e}`);
  }
};
expectError(() => core.loadModel(new Uint8Array([1, 2, 3]), "three-bytes.sfm"), 2, "three-bytes.sfm", "a 3-byte model");
const half = fs.readFileSync(path.join(dist, "stem-pooled.sfm")).subarray(0, 500000);
expectError(() => core.loadModel(half, "half.sfm"), 2, "half.sfm", "a truncated model");
expectError(() => analyze(model, new Float32Array(100), 1000), 1, "outside 8000..192000", "a 1 kHz stream");
// Silence and a long buffer in one call: every frame, nothing dropped (the C API burst bug's test).
const long = analyze(model, new Float32Array(48000 * 30), 48000);
check(long.length === 1800, `30 s of silence at 48 kHz gave ${long.length} frames, not 1800`);

// The package's own entry in Node, as a TTS or build pipeline imports it: Speechface.create() reads
// its dist/ files from file: URLs (no fetch), and the preset finds the default model's twin: a
// stream made after create() with { lowLatency: true } gets the twin's frames (the engine resolves
// it), the same as the twin run directly with the held triangle.
{
  const { Speechface } = await import(path.join(repo, "js", "src", "index.js"));
  const sf = await Speechface.create();
  const samples = new Float32Array(48000 * 3);
  for (let i = 0; i < samples.length; i++) samples[i] = 0.3 * Math.sin(2 * Math.PI * 220 * i / 48000) * (Math.sin(2 * Math.PI * 2 * i / 48000) > 0 ? 1 : 0.05);
  const viaEntry = sf.analyze(samples, 48000), direct = analyze(model, samples, 48000);
  check(viaEntry.length === direct.length && viaEntry.every((f, t) => f.points.every((v, d) => v === direct[t].points[d])),
        "Speechface.create() in Node: frames differ from core.js's");
  expectError(() => sf.analyze(samples, 48000, { lowLatency: true }), 4, "loadLowLatencyTwin", "lowLatency before the twin is loaded");
  await sf.loadLowLatencyTwin();
  const ll = sf.analyze(samples, 48000, { lowLatency: true }), twinHeld = analyze(twin, samples, 48000, { lowLatency: true });
  check(ll.length === twinHeld.length && ll.every((f, t) => f.points.every((v, d) => v === twinHeld[t].points[d])),
        "Speechface lowLatency after create(): not the twin's frames");
  const st = new Stream(sf.model, 48000, { lowLatency: true }), b = st.latencyBudgetMs;
  st.destroy();
  const stTwin = new Stream(twin, 48000, { lowLatency: true });
  check(Math.abs(b - stTwin.latencyBudgetMs) < 0.5, `lowLatency budget through the model ${b} ms, the twin's ${stTwin.latencyBudgetMs} ms`);
  stTwin.destroy();
  const byPath = await Speechface.create({ model: path.join(dist, "stem-pooled.sfm") });
  check(byPath.coordNames.length === sf.coordNames.length, "Speechface.create({ model: a path }) in Node");
  let missing = null;
  try { await Speechface.create({ model: path.join(tmp, "nope.sfm") }); } catch (e) { missing = e; }
  check(missing instanceof SpeechfaceError && missing.message.includes("nope.sfm"), `a missing model file: ${missing}`);
  console.log(`node_entry frames=${viaEntry.length} low_latency_frames=${ll.length} low_latency_budget_ms=${b.toFixed(2)}`);
}
// The SIMD128 cell-bound kernel against the plain one, as the native ISA kernels are held to it: the
// weigher's candidates come from its masks, so equal masks give the same frames bit for bit. The
// utterance at 48 kHz, both presets, each kernel in turn.
{
  const kernel = core.string(core.x.speechface_wasm_cell_kernel());
  check(kernel === "simd128", `the cell-bound kernel in wasm is ${kernel}, not simd128`);
  const bytes = fs.readFileSync(path.join(tmp, "in-48000.f32"));
  const samples = new Float32Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 4);
  for (const [m, lowLatency] of [[model, false], [twin, true], [model, true]]) {
    const t0 = performance.now();
    const simd = analyze(m, samples, 48000, { lowLatency, maxCandidates: lowLatency ? 20 : 256 });
    const t1 = performance.now();
    core.x.speechface_wasm_force_plain_kernels(1);
    const plain = analyze(m, samples, 48000, { lowLatency, maxCandidates: lowLatency ? 20 : 256 });
    core.x.speechface_wasm_force_plain_kernels(0);
    const t2 = performance.now();
    const same = simd.length === plain.length && simd.every((f, t) => f.points.every((v, d) => v === plain[t].points[d]) &&
                                                                        f.pcs.every((v, d) => v === plain[t].pcs[d]));
    check(same, `SIMD128 and plain cell-bound kernels give different frames (lowLatency ${lowLatency})`);
    console.log(`simd128_vs_plain frames=${simd.length} identical=${same} simd128_ms=${(t1 - t0).toFixed(1)} plain_ms=${(t2 - t1).toFixed(1)}`);
  }
}
fs.rmSync(tmp, { recursive: true, force: true });
if (failures) process.exit(1);
console.log("test_node: all checks passed");
