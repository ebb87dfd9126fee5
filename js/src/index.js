// speechface for the browser: the engine as WebAssembly, run in an AudioWorklet on the page's own
// audio, or over a whole recording at once. No server; the audio never leaves the page.
//
//   const sf = await Speechface.create();                   // the built-in model, beside the .wasm
//   const ctx = new AudioContext();
//   const node = await sf.createNode(ctx);
//   (await sf.microphone(ctx)).connect(node);
//   node.onframe = (f) => avatar.setMorph("jawOpen", f.blendshapes.jawOpen);
//   const frames = sf.analyze(float32Samples, 48000);     // offline: every frame of a file or TTS
// decodeFrames: for a page that streams to `speechface serve` instead, its binary frames.
import { Core, SpeechfaceError, analyze, recordToFrame } from "./core.js";

export { SpeechfaceError };
export { decodeFrames } from "./frames.js";

const MIN_RATE_HZ = 8000, MAX_RATE_HZ = 192000;
const MESSAGE_HEAD = 13;  // worklet.js: a message's slots before its records
const STATS_EVERY_FRAMES = 60;

const isNode = typeof globalThis.process === "object" && !!globalThis.process.versions?.node;

async function bytesOf(src, what) {
  if (src instanceof ArrayBuffer || ArrayBuffer.isView(src)) return src;
  const url = src instanceof URL ? src.href : String(src);
  if (isNode && (url.startsWith("file:") || !/^[a-z][a-z0-9+.-]*:/i.test(url))) {  // Node: a file: URL or a path
    const { readFile } = await import(/* webpackIgnore: true */ "node:fs/promises");
    try {
      const b = await readFile(url.startsWith("file:") ? new URL(url) : url);
      return b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength);
    } catch (e) {
      throw new SpeechfaceError(`${what}: cannot read ${url}: ${e.message}`, 1);
    }
  }
  let response;
  try {
    response = await fetch(url);
  } catch (e) {
    throw new SpeechfaceError(`${what}: cannot fetch ${url}: ${e.message}`, 1);
  }
  if (!response.ok)
    throw new SpeechfaceError(`${what}: ${url}: HTTP ${response.status}: check the URL (serve the file beside the page, ` +
                              "or pass its bytes)", 1);
  return response.arrayBuffer();
}

export class Speechface {
  // model: a URL (a path or file: URL in Node) or the bytes of a .sfm (default: stem-pooled.sfm
  // beside speechface.wasm, whose 20 ms twin stem-pooled-20ms.sfm the low-latency preset runs);
  // wasm: the same for speechface.wasm (default: dist/ of this package). lowLatency: the preset for
  // every stream (the held triangle and the twin: about 22 ms sooner; a stream's own
  // options.lowLatency wins). The twin is fetched here with lowLatency, else by the first
  // createNode that asks for the preset (or loadLowLatencyTwin()).
  static async create({ model, wasm, lowLatency = false } = {}) {
    const wasmBytes = await bytesOf(wasm ?? new URL("../dist/speechface.wasm", import.meta.url), "speechface.wasm");
    const modelSrc = model ?? new URL("../dist/stem-pooled.sfm", import.meta.url);
    const modelName = typeof modelSrc === "string" || modelSrc instanceof URL ? String(modelSrc).split("/").pop() : "model bytes";
    const modelBytes = await bytesOf(modelSrc, "speechface model");
    const module = await WebAssembly.compile(wasmBytes);
    const core = Core.createSync(module);
    const sf = new Speechface(module, core, core.loadModel(modelBytes, modelName), modelBytes, modelName);
    sf.twinSrc = model ? null : new URL("../dist/stem-pooled-20ms.sfm", import.meta.url);  // the default model's twin
    sf.lowLatency = lowLatency;
    if (lowLatency) await sf.loadLowLatencyTwin();
    return sf;
  }

  // The default model's 20 ms twin, attached to it (Model.setLowLatencyTwin); a model of your own may
  // be given one: loadLowLatencyTwin(urlOrBytes).
  async loadLowLatencyTwin(src = this.twinSrc) {
    if (this.twinBytes) return;
    if (!src) throw new SpeechfaceError("lowLatency: this model has no known 20 ms twin: pass loadLowLatencyTwin(url or bytes)", 1);
    const bytes = await bytesOf(src, "speechface twin model");
    const name = typeof src === "string" || src instanceof URL ? String(src).split("/").pop() : "twin bytes";
    this.model.setLowLatencyTwin(this.core.loadModel(bytes, name));
    this.twinBytes = bytes;
    this.twinName = name;
  }

  constructor(module, core, model, modelBytes, modelName) {
    this.lowLatency = false;
    this.twinSrc = null;
    this.twinBytes = null;
    this.twinName = null;
    this.module = module;
    this.core = core;
    this.model = model;
    this.modelBytes = modelBytes;
    this.modelName = modelName;
    this.version = core.version;
    this.coordNames = model.coordNames;
  }

  // Every frame of a whole recording (mono Float32Array at sampleRate).
  analyze(samples, sampleRate, options = {}) {
    checkRate(sampleRate);
    options = { lowLatency: this.lowLatency, ...options };
    if (options.lowLatency && this.twinSrc && !this.twinBytes)
      throw new SpeechfaceError("analyze with lowLatency: the 20 ms twin is not loaded: await sf.loadLowLatencyTwin() first " +
                                "(or create with { lowLatency: true })", 4);
    return analyze(this.model, samples, sampleRate, options);
  }

  // An AudioWorkletNode running the engine at the context's rate: connect a source to it; frames
  // arrive as node.onframe(frame). Rejects, naming the cause, when the context is suspended or the
  // worklet cannot start. options: { maxCandidates, smootherMs, controls, lowLatency, visemeNames: "vrm1" | "vrm0",
  // recordSeconds (keep what the node received: node.recorded()), reuseFrames (one frame object for
  // every onframe, updated in place: valid until the next; nothing allocated a frame), measureCompute
  // (time the engine's calls for stats.computeMs: two Date.now() calls a quantum, which allocate) }.
  async createNode(audioContext, options = {}) {
    options = { lowLatency: this.lowLatency, ...options };
    checkRate(audioContext.sampleRate);
    if (options.lowLatency && this.twinSrc) await this.loadLowLatencyTwin();
    if (audioContext.state === "suspended") {
      await Promise.race([audioContext.resume(), new Promise((r) => setTimeout(r, 1000))]);
      if (audioContext.state !== "running")
        throw new SpeechfaceError("the AudioContext is suspended (a browser starts audio only after a user gesture): " +
                                  "call audioContext.resume() from a click, then createNode", 4);
    }
    if (audioContext.state === "closed") throw new SpeechfaceError("the AudioContext is closed", 4);
    await audioContext.audioWorklet.addModule(new URL("./worklet.js", import.meta.url));
    const node = new AudioWorkletNode(audioContext, "speechface", {
      numberOfInputs: 1, numberOfOutputs: 1, outputChannelCount: [1], channelCountMode: "max",
      processorOptions: { module: this.module, modelBytes: this.modelBytes, modelName: this.modelName, options,
                          twinBytes: options.lowLatency ? this.twinBytes : undefined, twinName: this.twinName,
                          recordSeconds: options.recordSeconds || 0, measureCompute: !!options.measureCompute },
    });
    node.onframe = null;
    node.onstats = null;
    node.stats = null;
    await new Promise((resolve, reject) => {
      node.port.onmessage = (e) => {
        const m = e.data;
        if (m.type === "ready") {
          node.latencyBudgetMs = m.latencyBudgetMs;  // the engine's own: resampler, half a window, smoother, compute
          node.workletClock = m.clock;
          resolve();
        } else if (m.type === "error") {
          reject(new SpeechfaceError(`speechface worklet: ${m.message}`, m.code));
        }
      };
      node.onprocessorerror = () => reject(new SpeechfaceError("speechface worklet: the processor failed to start", 5));
    });
    // The worklet's messages: a Float64Array of frames (and its counters), or a plain object.
    const names = this.namesOf(options);
    let reused = null, statsAt = STATS_EVERY_FRAMES;
    node.port.onmessage = (e) => {
      const a = e.data;
      if (a instanceof Float64Array) {
        const count = a[0];
        for (let i = 0, at = MESSAGE_HEAD; i < count; i++) {
          const f = recordToFrame(a, at, names.blendshapes, names.visemes, options.reuseFrames ? reused : null);
          f.type = "frame";
          f.contextTime = a[4] + f.poseTime;  // the pose's instant in AudioContext time
          f.emitContextTime = a[5];           // the end of the quantum that made it
          at += 10 + f.pcs.length + f.points.length + names.blendshapes.length + names.visemes.length;
          reused = f;
          if (node.onframe) node.onframe(f);
        }
        if (count === 0 || a[1] >= statsAt) {
          while (statsAt <= a[1]) statsAt += STATS_EVERY_FRAMES;
          node.stats = {
            type: "stats", frames: a[1], quanta: a[2], computeMs: a[3], computeMsPerFrame: a[1] ? a[3] / a[1] : NaN,
            engine: { framesOut: a[6], audioBlocksDropped: a[7], samplesAnalysed: a[8], computeMeanMs: a[9],
                      computeMaxMs: a[10], latencyP50Ms: a[11], latencyP99Ms: a[12] },
          };
          if (node.onstats) node.onstats(node.stats);
        }
      } else if (a.type === "recorded" && node.onrecorded) {
        node.onrecorded(a);
      }
    };
    // With options.recordSeconds: the first seconds of what the node received, as the engine saw them.
    node.recorded = () => new Promise((resolve) => {
      node.onrecorded = (m) => resolve(m.samples);
      node.port.postMessage({ type: "recorded" });
    });
    // Budget in the page: the engine's, one render quantum, and the context's own input path.
    node.budgetMs = {
      engine: node.latencyBudgetMs,
      quantum: 1000 * 128 / audioContext.sampleRate,
      baseLatency: 1000 * (audioContext.baseLatency || 0),
    };
    // A node is processed when it reaches the destination: through a silent gain, so nothing plays.
    const mute = audioContext.createGain();
    mute.gain.value = 0;
    node.connect(mute).connect(audioContext.destination);
    return node;
  }

  // The control names frames carry (ARKit's twelve, then the visemes in options.visemeNames' set).
  namesOf(options) {
    const n = this.core.layout.num_controls, blendshapes = [], visemes = [];
    for (let c = 0; c < 12; c++) blendshapes.push(this.core.controlName(c, "arkit"));
    for (let c = 12; c < n; c++) visemes.push(this.core.controlName(c, options.visemeNames || "vrm1"));
    return { blendshapes, visemes };
  }

  // The microphone as a source node (no echo cancellation, noise suppression or gain control: they
  // change the spectrum the engine reads). Rejects with a clear message when permission is refused.
  async microphone(audioContext, constraints = {}) {
    let stream;
    try {
      stream = await navigator.mediaDevices.getUserMedia({
        audio: { echoCancellation: false, noiseSuppression: false, autoGainControl: false, ...constraints },
      });
    } catch (e) {
      if (e.name === "NotAllowedError")
        throw new SpeechfaceError("no microphone: permission refused: allow this page to use the microphone (the " +
                                  "browser's site settings), then call microphone() again", 4);
      throw new SpeechfaceError(`no microphone: ${e.name}: ${e.message}: connect one, or give createNode's node another source`, 1);
    }
    return audioContext.createMediaStreamSource(stream);
  }
}

function checkRate(rate) {
  if (!(rate >= MIN_RATE_HZ && rate <= MAX_RATE_HZ))
    throw new SpeechfaceError(`sample rate ${rate} Hz outside ${MIN_RATE_HZ}..${MAX_RATE_HZ}`, 1);
}
