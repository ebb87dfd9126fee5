// speechface for JavaScript: the types of src/index.js (browser) and src/core.js (any environment).

/** The C API's speechface_error, the code of every SpeechfaceError. */
export const enum ErrorCode {
  Argument = 1,   // a bad argument: a NULL, a value out of range, a bad rate, a missing file
  ModelFile = 2,  // a model file missing, unreadable, truncated or corrupt
  NoMemory = 3,
  State = 4,      // not now: a suspended AudioContext, a push after finish, the twin not loaded
  Internal = 5,   // a bug: please report it with the message
}

export class SpeechfaceError extends Error {
  code: ErrorCode;
}

export interface StreamOptions {
  /** Softmax over the K nearest codewords (default 20; 0 = the whole codebook). */
  maxCandidates?: number;
  /** Causal triangle length in ms (default 100: 2 frames of delay). */
  smootherMs?: number;
  /** Compute the avatar controls (default true). */
  controls?: boolean;
  /** Speech flag and controls gate, dBFS (default -45). */
  speechThresholdDb?: number;
  /** Input queue in blocks of up to 512 samples (default 512). */
  queueBlocks?: number;
  /** Viseme names: "vrm1" (aa ih ou ee oh, default) or "vrm0" (A I U E O). */
  visemeNames?: "vrm1" | "vrm0";
  /** The low-latency preset: the held triangle, one frame (16.7 ms) sooner; with the model's 20 ms twin
   *  (stem-pooled-20ms.sfm for the default model: Speechface.loadLowLatencyTwin) 5 ms more. Default false. */
  lowLatency?: boolean;
  /** createNode only: keep the first seconds of what the node received (node.recorded()). */
  recordSeconds?: number;
  /** createNode only: one frame object for every onframe, updated in place (valid until the next call). */
  reuseFrames?: boolean;
  /** createNode only: time the engine's calls for stats.computeMs (Date.now() twice a quantum, which
   *  allocates on the audio thread; without it computeMs stays 0). */
  measureCompute?: boolean;
}

/** The C API's speechface_stats (Stream.stats(); a node's stats.engine). */
export interface EngineStats {
  framesOut: number;
  /** Pushed while the input queue was full (push/pop only; process() drops nothing). */
  audioBlocksDropped: number;
  samplesAnalysed: number;
  computeMeanMs: number;
  computeMaxMs: number;
  /** Push of a pose's own audio -> its pop (push/pop only; 0 with process()). */
  latencyP50Ms: number;
  latencyP99Ms: number;
}

/** A node's counters, every 60 frames and when asked (node.port.postMessage({ type: "stats" })): node.stats, node.onstats. */
export interface NodeStats {
  type: "stats";
  frames: number;
  /** process() calls: 128-sample render quanta. */
  quanta: number;
  /** The worklet's time in the engine, summed, ms (with measureCompute; else 0). */
  computeMs: number;
  computeMsPerFrame: number;
  engine: EngineStats;
}

export interface Frame {
  /** Pose n (60 Hz). */
  index: number;
  /** n / 60 s: the stream time of the pose (delay-compensated). */
  poseTime: number;
  /** The engine's clock (s) when the pose's own audio was given to it: performance.now's (Node, a page's
   *  own Stream), or in a node the AudioContext's (whole ms of the quantum). */
  captureTime: number;
  /** The engine's clock (s) when the frame came out. */
  emitTime: number;
  speech: boolean;
  energy_db: number;
  /** Upper minus lower lip, vertical, mm. */
  aperture_mm: number;
  /** Point coordinates in mm, named by Speechface.coordNames ("UL_x", ...). */
  points: Float64Array;
  pcs: Float64Array;
  /** ARKit names (jawOpen, mouthClose, mouthFunnel, mouthPucker, mouthStretchLeft/Right, mouthSmileLeft/Right,
   *  mouthLowerDownLeft/Right, mouthUpperUpLeft/Right), each in [0, 1]; null with controls off. */
  blendshapes: Record<string, number> | null;
  /** VRM visemes (aa ih ou ee oh, or A I U E O), each in [0, 1]; null with controls off. */
  visemes: Record<string, number> | null;
  /** Push of the pose's own audio -> the frame, ms (the engine's clock). */
  latencyMs: number;
  /** In-page frames only: the pose's instant and the end of the quantum that made it, AudioContext seconds. */
  contextTime?: number;
  emitContextTime?: number;
  /** In-page frames only: "frame". */
  type?: "frame";
}

export interface SpeechfaceNode extends AudioWorkletNode {
  onframe: ((frame: Frame) => void) | null;
  onstats: ((stats: NodeStats) => void) | null;
  /** The last stats the worklet posted, or null before the first. */
  stats: NodeStats | null;
  /** The engine's clock in the worklet: "AudioContext" (the context's time, whole ms of the quantum). */
  workletClock: string;
  /** With options.recordSeconds: the first seconds the node received, at the context's rate. */
  recorded(): Promise<Float32Array>;
  /** The engine's own budget: resampler + half a window + smoother delay + compute, ms. */
  latencyBudgetMs: number;
  budgetMs: { engine: number; quantum: number; baseLatency: number };
}

export class Speechface {
  /** model, wasm: a URL (in Node also a path or file: URL) or the bytes (defaults: dist/stem-pooled.sfm and
   *  dist/speechface.wasm of this package). lowLatency: the preset for every stream (a stream's options win); the
   *  default model's 20 ms twin (dist/stem-pooled-20ms.sfm) is fetched then, else by the first createNode asking for it. */
  static create(options?: { model?: string | URL | ArrayBuffer | ArrayBufferView; wasm?: string | URL | ArrayBuffer | ArrayBufferView;
                            lowLatency?: boolean }): Promise<Speechface>;
  readonly lowLatency: boolean;
  readonly version: string;
  readonly coordNames: string[];
  /** The 20 ms twin the preset runs (default: the default model's); analyze with lowLatency needs it loaded. */
  loadLowLatencyTwin(src?: string | URL | ArrayBuffer | ArrayBufferView): Promise<void>;
  /** Every frame of a whole recording (mono samples at sampleRate, 8000 .. 192000 Hz). */
  analyze(samples: Float32Array, sampleRate: number, options?: StreamOptions): Frame[];
  /** An AudioWorkletNode running the engine at the context's rate; rejects if the context is suspended. */
  createNode(audioContext: BaseAudioContext, options?: StreamOptions): Promise<SpeechfaceNode>;
  /** The microphone without echo cancellation, noise suppression or gain control. */
  microphone(audioContext: AudioContext, constraints?: MediaTrackConstraints): Promise<MediaStreamAudioSourceNode>;
}

/** src/core.js: the engine in any JavaScript environment (Node, a worker, a worklet). */
export class Core {
  static create(wasm: ArrayBuffer | ArrayBufferView | WebAssembly.Module, options?: { nowMs?: () => number }): Promise<Core>;
  static createSync(module: WebAssembly.Module, options?: { nowMs?: () => number }): Core;
  readonly version: string;
  loadModel(bytes: ArrayBuffer | ArrayBufferView, name?: string): Model;
}
export class Model {
  readonly coordNames: string[];
  /** The model lowLatency streams run instead (same points); owned by this model afterwards. */
  setLowLatencyTwin(twin: Model): void;
  free(): void;
}
export class Stream {
  constructor(model: Model, inputRateHz: number, options?: StreamOptions);
  readonly latencyBudgetMs: number;
  /** false if some samples were dropped (the queue was full; counted in stats). */
  push(samples: Float32Array): boolean;
  pop(): Frame | null;
  /** One thread, no queue: the samples analysed now, onFrame called for each frame they complete (after finish(),
   *  process(null, onFrame) gives the last ones); returns the count. A stream takes push/pop or process, not both. */
  process(samples: Float32Array | null, onFrame: (frame: Frame) => void): number;
  finish(): void;
  stats(): EngineStats;
  destroy(): void;
}
export function analyze(model: Model, samples: Float32Array, inputRateHz: number, options?: StreamOptions): Frame[];

/** A frame of `speechface serve` (docs/PROTOCOL.md): the JSON frame's fields, as decodeFrames gives them. */
export interface ServeFrame {
  frame: number;
  pose_time_s: number;
  capture_time_s: number;
  pose_capture_time_s: number;
  emit_time_s: number;
  energy_db: number;
  aperture_mm: number | null;
  speech: boolean;
  pcs: number[];
  points: Record<string, number>;
  blendshapes?: Record<string, number>;
  visemes?: Record<string, number>;
}

/** serve's binary frames (the hello's "frames": "binary"): one binary message -> its frames, named by
 *  the stream's hello. Throws on a message that is not one. */
export function decodeFrames(message: ArrayBuffer,
                             hello: { points: string[]; blendshapes: string[]; visemes: string[] }): ServeFrame[];
