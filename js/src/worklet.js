// speechface in an AudioWorklet: the page's audio (a microphone, an <audio> element, TTS) into one
// engine Stream on the audio thread; frames go to the main thread over the node's port. Loaded by
// Speechface.createNode (index.js), which compiles the module and hands it over with the model.
import { Core, Stream } from "./core.js";

const now = () => (globalThis.performance && performance.now ? performance.now() : Date.now());
const STATS_EVERY_FRAMES = 60;

class SpeechfaceProcessor extends AudioWorkletProcessor {
  constructor(options) {
    super();
    const o = options.processorOptions || {};
    this.failed = false;
    try {
      this.core = Core.createSync(o.module, { nowMs: now });
      this.model = this.core.loadModel(o.modelBytes, o.modelName || "model");
      if (o.twinBytes) this.model.setLowLatencyTwin(this.core.loadModel(o.twinBytes, o.twinName || "twin"));
      this.stream = new Stream(this.model, sampleRate, o.options || {});
    } catch (e) {
      this.failed = true;
      this.port.postMessage({ type: "error", message: String((e && e.message) || e), code: (e && e.code) || 5 });
      return;
    }
    this.mono = new Float32Array(128);
    // recordSeconds > 0: keep the first seconds of what the node received (recorded(), for checks).
    this.record = new Float32Array(Math.max(0, Math.round((o.recordSeconds || 0) * sampleRate)));
    this.recorded = 0;
    this.firstFrame = -1;      // currentFrame of the first sample pushed
    this.computeMs = 0;        // push + pops, summed over process() calls
    this.frames = 0;
    this.quanta = 0;
    this.port.onmessage = (e) => {
      if (e.data && e.data.type === "stats") this.postStats();
      if (e.data && e.data.type === "recorded")
        this.port.postMessage({ type: "recorded", samples: this.record.slice(0, this.recorded), sampleRate });
    };
    this.port.postMessage({
      type: "ready", version: this.core.version, sampleRate, latencyBudgetMs: this.stream.latencyBudgetMs,
      clock: globalThis.performance && performance.now ? "performance.now" : "Date.now",
      coordNames: this.model.coordNames,
    });
  }

  postStats() {
    this.port.postMessage({
      type: "stats", frames: this.frames, quanta: this.quanta, computeMs: this.computeMs,
      computeMsPerFrame: this.frames ? this.computeMs / this.frames : NaN, engine: this.stream.stats(),
    });
  }

  process(inputs) {
    if (this.failed) return false;
    const input = inputs[0];
    const n = input && input.length ? input[0].length : 0;
    if (n === 0) return true;  // nothing connected yet
    if (this.mono.length < n) this.mono = new Float32Array(n);
    const mono = this.mono.subarray(0, n);
    mono.set(input[0]);
    if (input.length > 1) {
      for (let c = 1; c < input.length; c++) for (let i = 0; i < n; i++) mono[i] += input[c][i];
      for (let i = 0; i < n; i++) mono[i] /= input.length;
    }
    if (this.firstFrame < 0) this.firstFrame = currentFrame;
    if (this.recorded < this.record.length) {
      const k = Math.min(n, this.record.length - this.recorded);
      this.record.set(mono.subarray(0, k), this.recorded);
      this.recorded += k;
    }
    const t0 = now();
    const out = [];
    this.stream.process(mono, (f) => out.push(f));
    this.computeMs += now() - t0;
    this.quanta++;
    const emitContextTime = (currentFrame + n) / sampleRate;  // the end of this quantum, AudioContext time
    for (const f of out) {
      f.type = "frame";
      f.contextTime = this.firstFrame / sampleRate + f.poseTime;  // the pose's instant in AudioContext time
      f.emitContextTime = emitContextTime;
      this.port.postMessage(f);
      if (++this.frames % STATS_EVERY_FRAMES === 0) this.postStats();
    }
    return true;
  }
}

registerProcessor("speechface", SpeechfaceProcessor);
