// speechface in an AudioWorklet: the page's audio (a microphone, an <audio> element, TTS) into one
// engine Stream on the audio thread; frames go to the main thread over the node's port. Loaded by
// Speechface.createNode (index.js), which compiles the module and hands it over with the model.
//
// process() allocates nothing once running: the samples go into wasm memory through views made
// once, the frames come back as float64 records (Stream.copyRecord) into one preallocated
// Float64Array, and a quantum that completed frames posts that array once (structured clone copies it
// into the browser's own message buffer: nothing new on this thread's heap; transferring would need a
// new view of every returned buffer). A message: MESSAGE_HEAD slots (the frame count, the node's
// counters, the AudioContext times, the engine's stats), then the frames' records (index.js decodes).
// With measureCompute the node also times the engine's call (Date.now() twice a quantum: the one
// allocation it then makes, 24 bytes a quantum).
import { Core, Stream } from "./core.js";

// The engine's clock here. While the stream is built (its compute measurement) it reads Date.now (an
// AudioWorkletGlobalScope has no performance object); then the AudioContext's own clock, whole ms of
// currentFrame, set once a quantum: Date.now() returns a new 12-byte heap number every call, and a
// number a JS function returns to wasm is boxed unless it is a small integer. Numbers that change
// every quantum live in typed arrays (a double stored in an object's field is a new heap number).
const clock = { live: true, quantumMs: new Int32Array(1) };
const now = () => (clock.live ? Date.now() : clock.quantumMs[0]);
// count, frames, quanta, computeMs, the first sample's AudioContext time, the quantum's end in it,
// then Stream.copyStats's seven figures.
const MESSAGE_HEAD = 13;
const MAX_FRAMES_PER_MESSAGE = 8;  // a 128-sample quantum completes 1 frame at most, at 8 kHz and up

class SpeechfaceProcessor extends AudioWorkletProcessor {
  constructor(options) {
    super();
    const o = options.processorOptions || {};
    this.failed = false;
    clock.live = true;
    try {
      this.core = Core.createSync(o.module, { nowMs: now });
      this.model = this.core.loadModel(o.modelBytes, o.modelName || "model");
      if (o.twinBytes) this.model.setLowLatencyTwin(this.core.loadModel(o.twinBytes, o.twinName || "twin"));
      this.stream = new Stream(this.model, sampleRate, o.options || {});
      clock.live = false;
    } catch (e) {
      this.failed = true;
      this.port.postMessage({ type: "error", message: String((e && e.message) || e), code: (e && e.code) || 5 });
      return;
    }
    this.measureCompute = !!o.measureCompute;  // Date.now() around the engine's call: 2 heap numbers a quantum
    this.mono = new Float32Array(128);
    // recordSeconds > 0: keep the first seconds of what the node received (recorded(), for checks).
    this.record = new Float32Array(Math.max(0, Math.round((o.recordSeconds || 0) * sampleRate)));
    this.recorded = 0;
    this.firstFrame = -1;      // currentFrame of the first sample pushed
    this.counts = new Float64Array(3);  // frames, quanta (process() calls), computeMs (the engine's calls, summed)
    this.slots = 0;    // a record's size, known from the first frame
    this.outs = null;  // outs[m]: the message of m frames, made once
    this.port.onmessage = (e) => {
      if (e.data && e.data.type === "stats") {  // asked for now: a message of no frames
        const head = new Float64Array(MESSAGE_HEAD);
        head.set(this.counts, 1);
        head[4] = this.firstFrame / sampleRate;
        this.stream.copyStats(head, 6);
        this.port.postMessage(head);
      }
      if (e.data && e.data.type === "recorded")
        this.port.postMessage({ type: "recorded", samples: this.record.slice(0, this.recorded), sampleRate });
    };
    this.port.postMessage({
      type: "ready", version: this.core.version, sampleRate, latencyBudgetMs: this.stream.latencyBudgetMs,
      clock: "AudioContext",
      coordNames: this.model.coordNames, blendshapeNames: this.stream.blendshapeNames, visemeNames: this.stream.visemeNames,
    });
  }

  // The frames of the last engine call, MAX_FRAMES_PER_MESSAGE a message, with the counters; n: the
  // quantum's samples (integers in, no number boxed for the call).
  post(k, n) {
    if (!this.outs) {
      this.slots = this.stream.recordSlots(0);
      this.outs = [null];
      for (let m = 1; m <= MAX_FRAMES_PER_MESSAGE; m++) this.outs.push(new Float64Array(MESSAGE_HEAD + m * this.slots));
    }
    for (let i = 0; i < k; ) {
      const m = Math.min(k - i, MAX_FRAMES_PER_MESSAGE), out = this.outs[m];
      for (let j = 0; j < m; j++, i++) {
        const at = MESSAGE_HEAD + j * this.slots;
        this.stream.copyRecord(i, out, at);
      }
      this.counts[0] += m;
      out[0] = m;
      out[1] = this.counts[0];
      out[2] = this.counts[1];
      out[3] = this.counts[2];
      out[4] = this.firstFrame / sampleRate;
      out[5] = (currentFrame + n) / sampleRate;  // the end of this quantum, AudioContext time
      this.stream.copyStats(out, 6);
      this.port.postMessage(out);
    }
  }

  process(inputs) {
    if (this.failed) return false;
    const input = inputs[0];
    const n = input && input.length ? input[0].length : 0;
    if (n === 0) return true;  // nothing connected yet
    if (this.mono.length !== n) this.mono = new Float32Array(n);  // quanta are 128 samples today
    const mono = this.mono;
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
    clock.quantumMs[0] = (currentFrame * 1000) / sampleRate;
    let k;
    if (this.measureCompute) {
      const t0 = Date.now();
      k = this.stream.processRaw(mono, n);
      this.counts[2] += Date.now() - t0;
    } else {
      k = this.stream.processRaw(mono, n);
    }
    this.counts[1] += 1;
    if (k) this.post(k, n);
    return true;
  }
}

registerProcessor("speechface", SpeechfaceProcessor);
