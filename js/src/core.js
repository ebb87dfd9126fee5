// speechface core for any JavaScript environment (a page, an AudioWorklet, a worker, Node): the
// standalone speechface.wasm (the C API of include/speechface/speechface.h) behind a small class
// API. No emscripten glue: the module imports three calls, given here, so the same file runs where
// there is no fetch, no window and no performance object (an AudioWorkletGlobalScope).

// Field order of speechface_wasm_layout() (wasm/bindings.cpp).
const LAYOUT = [
  "frame_size", "f_index", "f_pose_time_s", "f_capture_time_s", "f_emit_time_s", "f_speech", "f_energy_db",
  "f_aperture_mm", "f_n_pcs", "f_n_coords", "f_pcs", "f_points", "f_has_controls", "f_controls",
  "options_size", "o_max_candidates", "o_smoother_ms", "o_controls", "o_speech_threshold_db", "o_queue_blocks",
  "o_low_latency",
  "stats_size", "s_frames_out", "s_audio_blocks_dropped", "s_samples_analysed", "s_compute_mean_ms",
  "s_compute_max_ms", "s_latency_p50_ms", "s_latency_p99_ms",
  "max_pcs", "max_point_coords", "num_controls",
];

export const NAME_SETS = { arkit: 0, vrm1: 1, vrm0: 2 };
export const RECORD_SLOTS = 10;  // Stream.copyRecord's fixed slots before the PCs

// A record of Stream.copyRecord at a[at] as the frame object process() gives; into f when given (its
// arrays and dictionaries reused), else a new one.
export function recordToFrame(a, at, blendshapeNames, visemeNames, f = null) {
  const nPcs = a[at + 8], nCoords = a[at + 9];
  if (!f || f.pcs.length !== nPcs || f.points.length !== nCoords) f = { index: 0, poseTime: 0, captureTime: 0, emitTime: 0, speech: false, energy_db: 0, aperture_mm: 0,
                pcs: new Float64Array(nPcs), points: new Float64Array(nCoords), blendshapes: null, visemes: null, latencyMs: 0 };
  f.index = a[at]; f.poseTime = a[at + 1]; f.captureTime = a[at + 2]; f.emitTime = a[at + 3];
  f.speech = a[at + 4] !== 0; f.energy_db = a[at + 5]; f.aperture_mm = a[at + 6];
  let q = at + RECORD_SLOTS;
  f.pcs.set(a.subarray(q, q + nPcs)); q += nPcs;
  f.points.set(a.subarray(q, q + nCoords)); q += nCoords;
  f.latencyMs = f.captureTime > 0 ? 1000 * (f.emitTime - f.captureTime) : NaN;
  if (a[at + 7]) {
    const bs = f.blendshapes || {}, vis = f.visemes || {};
    for (let i = 0; i < blendshapeNames.length; i++) bs[blendshapeNames[i]] = a[q++];
    for (let i = 0; i < visemeNames.length; i++) vis[visemeNames[i]] = a[q++];
    f.blendshapes = bs; f.visemes = vis;
  } else {
    f.blendshapes = f.visemes = null;
  }
  return f;
}
export const N_BLENDSHAPES = 12;  // controls 0..11 are ARKit blendshapes, 12..16 the five visemes

export class SpeechfaceError extends Error {
  constructor(message, code = 0) {
    super(message);
    this.name = "SpeechfaceError";
    this.code = code;
  }
}

// A little-endian 64-bit count below 2^53 as a Number, without a BigInt (which would allocate).
function u64(dv, p) {
  return dv.getUint32(p, true) + 4294967296 * dv.getUint32(p + 4, true);
}

// The clock the engine's latency figures use, in seconds: performance.now() where there is one,
// else Date.now() (an AudioWorkletGlobalScope has neither performance nor a finer clock).
function defaultNowMs() {
  const p = globalThis.performance;
  return p && typeof p.now === "function" ? p.now() : Date.now();
}

export class Core {
  // wasm: the bytes of speechface.wasm (ArrayBuffer or typed array) or a compiled WebAssembly.Module.
  // nowMs: a clock in milliseconds (default: performance.now or Date.now).
  static async create(wasm, { nowMs = defaultNowMs } = {}) {
    const module = wasm instanceof WebAssembly.Module ? wasm : await WebAssembly.compile(wasm);
    return Core.createSync(module, { nowMs });
  }

  // Synchronous, for a worklet's constructor: a module compiled elsewhere and passed in.
  static createSync(module, { nowMs = defaultNowMs } = {}) {
    return new Core(new WebAssembly.Instance(module, Core.imports(nowMs)));
  }

  static imports(nowMs) {
    return {
      wasi_snapshot_preview1: {
        proc_exit(code) {
          throw new SpeechfaceError(`speechface.wasm exited (${code}): an abort inside the engine`, 5);
        },
      },
      env: { emscripten_notify_memory_growth() {}, speechface_now_ms: nowMs },  // the engine's clock (engine/realtime.cpp)
    };
  }

  constructor(instance) {
    this.x = instance.exports;
    this.memory = this.x.memory;
    this.x._initialize();  // the C++ static constructors
    const table = this.scratch(4);
    const n = this.x.speechface_wasm_layout(table);
    const at = this.u32()[table >> 2];
    const values = new Int32Array(this.memory.buffer, at, n);
    if (n !== LAYOUT.length) throw new SpeechfaceError(`speechface.wasm layout has ${n} entries, core.js knows ${LAYOUT.length}`, 5);
    this.layout = Object.fromEntries(LAYOUT.map((k, i) => [k, values[i]]));
    this.x.free(table);
    this.version = this.string(this.x.speechface_version());
  }

  u32() { return new Uint32Array(this.memory.buffer); }
  scratch(n) {
    const p = this.x.malloc(n);
    if (!p) throw new SpeechfaceError(`speechface.wasm: out of memory (${n} bytes)`, 3);
    return p;
  }
  string(ptr) {
    if (!ptr) return null;
    const bytes = new Uint8Array(this.memory.buffer, ptr);
    let end = 0;
    while (bytes[end] !== 0) end++;
    let s = "";  // UTF-8 by hand: no TextDecoder in an AudioWorkletGlobalScope
    for (let i = 0; i < end; ) {
      const b = bytes[i++];
      if (b < 0x80) s += String.fromCharCode(b);
      else if (b < 0xe0) s += String.fromCharCode(((b & 0x1f) << 6) | (bytes[i++] & 0x3f));
      else if (b < 0xf0) s += String.fromCharCode(((b & 0x0f) << 12) | ((bytes[i++] & 0x3f) << 6) | (bytes[i++] & 0x3f));
      else {
        const cp = ((b & 0x07) << 18) | ((bytes[i++] & 0x3f) << 12) | ((bytes[i++] & 0x3f) << 6) | (bytes[i++] & 0x3f);
        s += String.fromCodePoint(cp);
      }
    }
    return s;
  }
  cstring(s) {
    const utf8 = unescape(encodeURIComponent(s));
    const p = this.scratch(utf8.length + 1);
    const bytes = new Uint8Array(this.memory.buffer, p, utf8.length + 1);
    for (let i = 0; i < utf8.length; i++) bytes[i] = utf8.charCodeAt(i);
    bytes[utf8.length] = 0;
    return p;
  }
  error(what) {
    const code = this.x.speechface_last_error_code();
    return new SpeechfaceError(`${what}: ${this.string(this.x.speechface_last_error())}`, code);
  }

  // A .sfm model's bytes (ArrayBuffer or typed array); name appears in its errors.
  loadModel(bytes, name = "model bytes") {
    const src = bytes instanceof ArrayBuffer ? new Uint8Array(bytes) : new Uint8Array(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    const p = this.scratch(Math.max(src.length, 1));
    new Uint8Array(this.memory.buffer, p, src.length).set(src);
    const cname = this.cstring(name);
    const m = this.x.speechface_model_load_memory(p, src.length, cname);
    this.x.free(p);
    this.x.free(cname);
    if (!m) {
      const e = this.error("speechface model");
      if (e.code === 2) e.message += ": give a .sfm model, as `speechface train` writes (js/dist/stem-pooled.sfm is the built-in)";
      throw e;
    }
    return new Model(this, m);
  }

  controlName(control, nameSet = "arkit") {
    const set = typeof nameSet === "number" ? nameSet : NAME_SETS[nameSet];
    if (set === undefined) throw new SpeechfaceError(`unknown name set ${nameSet} (arkit, vrm1, vrm0)`, 1);
    return this.string(this.x.speechface_control_name(control, set));
  }
}

export class Model {
  constructor(core, ptr) {
    this.core = core;
    this.ptr = ptr;
    const x = core.x;
    this.coordNames = [];
    for (let i = 0, n = x.speechface_model_n_coords(ptr); i < n; i++) this.coordNames.push(core.string(x.speechface_model_coord_name(ptr, i)));
    this.supported = [];
    for (let c = 0; c < core.layout.num_controls; c++) this.supported.push(x.speechface_model_supports_control(ptr, c) === 1);
  }
  // The model lowLatency streams run instead (its 20 ms twin, stem-pooled-20ms.sfm beside
  // stem-pooled.sfm): the engine resolves the preset through it. The twin is freed with this model.
  setLowLatencyTwin(twin) {
    if (this.core.x.speechface_model_set_low_latency_twin(this.ptr, twin.ptr) < 0) throw this.core.error("speechface twin");
    twin.ptr = 0;  // owned by this model now
    this.hasTwin = true;
  }
  free() {
    if (this.ptr) this.core.x.speechface_model_free(this.ptr);
    this.ptr = 0;
  }
}

// One stream: audio at its rate in, 60 Hz frames out, on one thread (no threads inside): process()
// (speechface_stream_process: no queue; what the worklet and analyze use), or push() and pop() (the
// C API's queued pair). A stream takes one pair or the other for life.
export class Stream {
  // options: { maxCandidates, smootherMs, controls (bool), speechThresholdDb, queueBlocks, visemeNames,
  // lowLatency (the preset: the held triangle, and the model's 20 ms twin if it has one:
  // Model.setLowLatencyTwin) }
  constructor(model, inputRateHz, options = {}) {
    const core = model.core, x = core.x, L = core.layout;
    if (!model.ptr) throw new SpeechfaceError("the model was freed", 1);
    this.core = core;
    this.model = model;
    this.inputRateHz = inputRateHz;
    const o = core.scratch(L.options_size);
    const dv = new DataView(core.memory.buffer);
    dv.setUint32(o, L.options_size, true);
    x.speechface_options_default(o);
    const v = new DataView(core.memory.buffer);
    if (options.maxCandidates !== undefined) v.setInt32(o + L.o_max_candidates, options.maxCandidates, true);
    if (options.smootherMs !== undefined) v.setFloat64(o + L.o_smoother_ms, options.smootherMs, true);
    if (options.controls !== undefined) v.setInt32(o + L.o_controls, options.controls ? 1 : 0, true);
    if (options.speechThresholdDb !== undefined) v.setFloat64(o + L.o_speech_threshold_db, options.speechThresholdDb, true);
    if (options.queueBlocks !== undefined) v.setInt32(o + L.o_queue_blocks, options.queueBlocks, true);
    if (options.lowLatency !== undefined) v.setInt32(o + L.o_low_latency, options.lowLatency ? 1 : 0, true);
    this.ptr = x.speechface_stream_create(model.ptr, inputRateHz, o);
    x.free(o);
    if (!this.ptr) throw core.error("speechface stream");
    this.frame = core.scratch(L.frame_size);
    new DataView(core.memory.buffer).setUint32(this.frame, L.frame_size, true);
    this.capacity = 0;
    this.samples = 0;
    this.framesCapacity = 0;
    this.framesBuf = 0;
    this.views = null;
    const names = options.visemeNames || "vrm1";
    this.blendshapeNames = [];
    for (let c = 0; c < N_BLENDSHAPES; c++) this.blendshapeNames.push(core.controlName(c, "arkit"));
    this.visemeNames = [];
    for (let c = N_BLENDSHAPES; c < L.num_controls; c++) this.visemeNames.push(core.controlName(c, names));
    this.latencyBudgetMs = x.speechface_stream_latency_budget_ms(this.ptr);
  }

  // Mono float samples at the stream's rate. Returns false if some were dropped (the queue was full).
  push(samples) {
    const x = this.core.x;
    if (!this.ptr) throw new SpeechfaceError("the stream was destroyed", 4);
    if (samples.length > this.capacity) {
      if (this.samples) x.free(this.samples);
      this.capacity = Math.max(samples.length, 1024);
      this.samples = this.core.scratch(this.capacity * 4);
    }
    new Float32Array(this.core.memory.buffer, this.samples, samples.length).set(samples);
    const r = x.speechface_stream_push(this.ptr, this.samples, samples.length);
    if (r < 0) throw this.core.error("speechface push");
    return r === 0;
  }

  // The next frame, or null when none is ready (or, after finish(), none is left).
  pop() {
    const r = this.core.x.speechface_stream_pop(this.ptr, this.frame);
    if (r < 0) throw this.core.error("speechface pop");
    return r === 1 ? this.readFrame() : null;
  }

  // Mono float samples at the stream's rate, analysed now: calls onFrame(frame) for each frame they
  // complete (after finish(), process() with no samples gives the last ones); returns the count.
  // The wasm buffers grow only when a larger block than any before comes.
  process(samples, onFrame) {
    const k = this.processRaw(samples, samples ? samples.length : 0);
    for (let i = 0; i < k; i++) onFrame(this.readFrame(this.framesBuf + i * this.core.layout.frame_size));
    return k;
  }

  // process() without frame objects: the first n samples in, the count of frames out, which stay in
  // the stream's wasm buffer until the next call (copyRecord reads them). Allocates nothing once its
  // buffers have the size of the largest block so far (an AudioWorklet's process() runs it).
  processRaw(samples, n) {
    const x = this.core.x, L = this.core.layout;
    if (!this.ptr) throw new SpeechfaceError("the stream was destroyed", 4);
    if (n > this.capacity) {
      if (this.samples) x.free(this.samples);
      this.capacity = Math.max(n, 1024);
      this.samples = this.core.scratch(this.capacity * 4);
      this.views = null;
    }
    // The end (n = 0 after finish) completes the last windows and the smoother's flush: its own bound.
    const need = x.speechface_stream_max_frames(this.ptr, n ? Math.max(n, 1024) : 0);
    if (need > this.framesCapacity) {
      if (this.framesBuf) x.free(this.framesBuf);
      this.framesCapacity = need;
      this.framesBuf = this.core.scratch(need * L.frame_size);
      this.views = null;
    }
    const v = this.viewsOf();
    v.dv.setUint32(this.framesBuf, L.frame_size, true);
    if (n) v.samples.set(n === samples.length ? samples : samples.subarray(0, n));
    const k = x.speechface_stream_process(this.ptr, this.samples, n, this.framesBuf, this.framesCapacity);
    if (k < 0) throw this.core.error("speechface process");
    return k;
  }

  // Views of the wasm memory, made again only when it grew or a buffer moved.
  viewsOf() {
    const buf = this.core.memory.buffer;
    if (!this.views || this.views.buffer !== buf)
      this.views = { buffer: buf, dv: new DataView(buf), samples: new Float32Array(buf, this.samples, this.capacity) };
    return this.views;
  }

  // Frame i of the last processRaw as float64 slots at out[at ..] (RECORD_SLOTS: index, poseTime,
  // captureTime, emitTime, speech, energy_db, aperture_mm, hasControls, nPcs, nCoords; then the PCs,
  // the point coordinates and the controls); returns the slots written. No allocation.
  recordSlots(i) {
    const L = this.core.layout, dv = this.viewsOf().dv, p = this.framesBuf + i * L.frame_size;
    return RECORD_SLOTS + dv.getInt32(p + L.f_n_pcs, true) + dv.getInt32(p + L.f_n_coords, true) + L.num_controls;
  }
  copyRecord(i, out, at) {
    const L = this.core.layout, dv = this.viewsOf().dv, p = this.framesBuf + i * L.frame_size;
    const nPcs = dv.getInt32(p + L.f_n_pcs, true), nCoords = dv.getInt32(p + L.f_n_coords, true);
    out[at] = u64(dv, p + L.f_index);
    out[at + 1] = dv.getFloat64(p + L.f_pose_time_s, true);
    out[at + 2] = dv.getFloat64(p + L.f_capture_time_s, true);
    out[at + 3] = dv.getFloat64(p + L.f_emit_time_s, true);
    out[at + 4] = dv.getInt32(p + L.f_speech, true);
    out[at + 5] = dv.getFloat64(p + L.f_energy_db, true);
    out[at + 6] = dv.getFloat64(p + L.f_aperture_mm, true);
    out[at + 7] = dv.getInt32(p + L.f_has_controls, true);
    out[at + 8] = nPcs;
    out[at + 9] = nCoords;
    let q = at + RECORD_SLOTS;
    for (let j = 0; j < nPcs; j++) out[q++] = dv.getFloat64(p + L.f_pcs + 8 * j, true);
    for (let j = 0; j < nCoords; j++) out[q++] = dv.getFloat64(p + L.f_points + 8 * j, true);
    for (let j = 0; j < L.num_controls; j++) out[q++] = dv.getFloat32(p + L.f_controls + 4 * j, true);
    return q - at;
  }

  finish() {
    if (this.core.x.speechface_stream_finish(this.ptr) < 0) throw this.core.error("speechface finish");
  }

  stats() {
    const L = this.core.layout, x = this.core.x;
    const p = this.core.scratch(L.stats_size);
    new DataView(this.core.memory.buffer).setUint32(p, L.stats_size, true);
    if (x.speechface_stream_stats(this.ptr, p) < 0) {
      x.free(p);
      throw this.core.error("speechface stats");
    }
    const v = new DataView(this.core.memory.buffer);
    const s = {
      framesOut: Number(v.getBigUint64(p + L.s_frames_out, true)),
      audioBlocksDropped: Number(v.getBigUint64(p + L.s_audio_blocks_dropped, true)),
      samplesAnalysed: Number(v.getBigInt64(p + L.s_samples_analysed, true)),
      computeMeanMs: v.getFloat64(p + L.s_compute_mean_ms, true),
      computeMaxMs: v.getFloat64(p + L.s_compute_max_ms, true),
      latencyP50Ms: v.getFloat64(p + L.s_latency_p50_ms, true),
      latencyP99Ms: v.getFloat64(p + L.s_latency_p99_ms, true),
    };
    x.free(p);
    return s;
  }

  // stats()'s seven figures (framesOut, audioBlocksDropped, samplesAnalysed, computeMeanMs,
  // computeMaxMs, latencyP50Ms, latencyP99Ms) at out[at ..], through one buffer kept for it: no allocation.
  copyStats(out, at) {
    const L = this.core.layout, x = this.core.x;
    if (!this.statsBuf) this.statsBuf = this.core.scratch(L.stats_size);
    let dv = this.viewsOf().dv;
    dv.setUint32(this.statsBuf, L.stats_size, true);
    if (x.speechface_stream_stats(this.ptr, this.statsBuf) < 0) throw this.core.error("speechface stats");
    dv = this.viewsOf().dv;
    const p = this.statsBuf;
    out[at] = u64(dv, p + L.s_frames_out);
    out[at + 1] = u64(dv, p + L.s_audio_blocks_dropped);
    out[at + 2] = u64(dv, p + L.s_samples_analysed);
    out[at + 3] = dv.getFloat64(p + L.s_compute_mean_ms, true);
    out[at + 4] = dv.getFloat64(p + L.s_compute_max_ms, true);
    out[at + 5] = dv.getFloat64(p + L.s_latency_p50_ms, true);
    out[at + 6] = dv.getFloat64(p + L.s_latency_p99_ms, true);
  }

  destroy() {
    const x = this.core.x;
    if (this.ptr) x.speechface_stream_destroy(this.ptr);
    if (this.frame) x.free(this.frame);
    if (this.samples) x.free(this.samples);
    if (this.framesBuf) x.free(this.framesBuf);
    if (this.statsBuf) x.free(this.statsBuf);
    this.ptr = this.frame = this.samples = this.framesBuf = this.statsBuf = 0;
  }

  readFrame(p = this.frame) {
    const L = this.core.layout, buf = this.core.memory.buffer;
    const v = new DataView(buf);
    const nPcs = v.getInt32(p + L.f_n_pcs, true), nCoords = v.getInt32(p + L.f_n_coords, true);
    const f = {
      index: Number(v.getBigInt64(p + L.f_index, true)),
      poseTime: v.getFloat64(p + L.f_pose_time_s, true),
      captureTime: v.getFloat64(p + L.f_capture_time_s, true),
      emitTime: v.getFloat64(p + L.f_emit_time_s, true),
      speech: v.getInt32(p + L.f_speech, true) !== 0,
      energy_db: v.getFloat64(p + L.f_energy_db, true),
      aperture_mm: v.getFloat64(p + L.f_aperture_mm, true),
      pcs: new Float64Array(buf.slice(p + L.f_pcs, p + L.f_pcs + 8 * nPcs)),
      points: new Float64Array(buf.slice(p + L.f_points, p + L.f_points + 8 * nCoords)),
      blendshapes: null,
      visemes: null,
    };
    // Push of the pose's own audio -> this pop (the C API's latency), in ms.
    f.latencyMs = f.captureTime > 0 ? 1000 * (f.emitTime - f.captureTime) : NaN;
    if (v.getInt32(p + L.f_has_controls, true)) {
      const c = new Float32Array(buf, p + L.f_controls, L.num_controls);
      f.blendshapes = {};
      for (let i = 0; i < N_BLENDSHAPES; i++) f.blendshapes[this.blendshapeNames[i]] = c[i];
      f.visemes = {};
      for (let i = N_BLENDSHAPES; i < L.num_controls; i++) f.visemes[this.visemeNames[i - N_BLENDSHAPES]] = c[i];
    }
    return f;
  }
}

// Every frame of a whole recording (a file, TTS output), processed a block at a time on this thread.
export function analyze(model, samples, inputRateHz, options = {}) {
  const s = new Stream(model, inputRateHz, options);
  const frames = [];
  const take = (f) => frames.push(f);
  try {
    const block = 4096;
    for (let i = 0; i < samples.length; i += block) s.process(samples.subarray(i, Math.min(i + block, samples.length)), take);
    s.finish();
    s.process(null, take);
  } finally {
    s.destroy();
  }
  return frames;
}
