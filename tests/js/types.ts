// The package's types (js/index.d.ts) as a page and a Node pipeline use them: compiled by tsc
// --strict --noEmit (tests/js/test_types.sh), so a declaration that does not type-check, or that an
// ordinary use cannot compile against, fails the suite.
import { Speechface, SpeechfaceError, ErrorCode, Stream, analyze, Frame, EngineStats, NodeStats, SpeechfaceNode, decodeFrames } from "../../js/index";

async function page(ctx: AudioContext): Promise<number> {
  const sf = await Speechface.create({ lowLatency: false });
  await sf.loadLowLatencyTwin();
  const node: SpeechfaceNode = await sf.createNode(ctx, { lowLatency: true, visemeNames: "vrm0", recordSeconds: 2 });
  let last = 0;
  node.onframe = (f: Frame) => {
    const jaw: number = f.blendshapes ? f.blendshapes.jawOpen : 0;
    const lag: number = f.emitTime - f.captureTime + (f.contextTime ?? 0) + (f.emitContextTime ?? 0);
    last = jaw + lag + f.latencyMs + f.aperture_mm + f.energy_db + f.points[0] + f.pcs[0] + f.index + f.poseTime;
  };
  node.onstats = (s: NodeStats) => { last = s.computeMsPerFrame + s.quanta + s.engine.computeMeanMs; };
  const st: NodeStats | null = node.stats;
  const rec: Float32Array = await node.recorded();
  const clock: string = node.workletClock;
  (await sf.microphone(ctx as AudioContext)).connect(node);
  return last + (st ? st.frames : 0) + rec.length + clock.length + node.budgetMs.engine + node.latencyBudgetMs;
}

function offline(sf: Speechface, x: Float32Array): number {
  try {
    const frames: Frame[] = sf.analyze(x, 48000, { maxCandidates: 20, smootherMs: 100, controls: true });
    return frames.length;
  } catch (e) {
    if (e instanceof SpeechfaceError && e.code === ErrorCode.State) return -1;
    throw e;
  }
}

function oneThread(s: Stream, x: Float32Array): EngineStats {
  const got: Frame[] = [];
  s.process(x, (f) => got.push(f));
  s.finish();
  s.process(null, (f) => got.push(f));
  const stats: EngineStats = s.stats();
  return stats;
}

export { page, offline, oneThread, analyze, decodeFrames };
