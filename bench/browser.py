#!/usr/bin/python3
"""The engine in the page, measured in headless Chromium (Debian's chromium + chromium-driver +
python3-selenium), beside the native build in the same run:
  - latency: the burst train of `speechface latency` (bench_browser train) played by an
    AudioBufferSourceNode into the in-page engine's AudioWorkletNode, onsets in the AudioContext
    clock; each burst's latency by the same pose-centre rule (bench_browser measure), to the end of the
    render quantum that made the frame (worklet) and to the main thread's receipt (ctx.currentTime
    when the frame arrived: what a renderer sees);
  - compute per frame: in the worklet (Date.now summed over its process() calls: the worklet has no
    finer clock), in Node (the same wasm, performance.now) and native (the C API's compute_mean_ms),
    on the same train at 48 kHz.
usage: python3 bench/browser.py [--bursts 50]      (after scripts/ci/setup.sh: build/ and js/dist/)
Prints key=value lines; docs/BROWSER.md quotes them."""
import argparse, json, os, subprocess, sys, time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.join(ROOT, "tests"))
from chromium import chromium, static_server  # tests/chromium.py

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bursts", type=int, default=50)
    ap.add_argument("--rate", type=int, default=48000)
    args = ap.parse_args()
    out = os.path.join(ROOT, "bench", "out", "browser"); os.makedirs(out, exist_ok=True)
    tool = os.path.join(ROOT, "build", "bench", "bench_browser")
    print(subprocess.run([tool, "train", "--rate", str(args.rate), "--bursts", str(args.bursts), "--seed", "1", "--out", out],
                         check=True, capture_output=True, text=True).stdout.strip())
    with static_server(ROOT) as port:
        driver = chromium()
        try:
            driver.get("http://127.0.0.1:%d/bench/browser/latency.html?train=/bench/out/browser/bursts.wav&rate=%d" % (port, args.rate))
            deadline = time.time() + args.bursts * 0.8 + 30
            while time.time() < deadline:
                r = driver.execute_script("return window.result && {done: window.result.done, errors: window.result.errors}")
                if r and (r["done"] or r["errors"]): break
                time.sleep(0.5)
            res = driver.execute_script("return window.result")
        finally:
            driver.quit()
    if res["errors"] or not res["done"]:
        print("browser: page errors %s (done %s)" % (res["errors"], res["done"])); return 1
    onsets = os.path.join(out, "onsets.txt")
    lines = {}
    for what, col in [("worklet", 1), ("main_thread", 3)]:
        fr = os.path.join(out, "frames-%s.txt" % what)
        with open(fr, "w") as f:
            for fm in res["frames"]:
                f.write("%d %.6f %.3f\n" % (fm[0], fm[col], fm[2]))
        m = subprocess.run([tool, "measure", onsets, fr, repr(res["start"]), str(res["bufferRate"])], capture_output=True, text=True)
        lines[what] = m.stdout.strip() or m.stderr.strip()
        print("browser_latency emit=%s %s" % (what, lines[what]))
    st = res["stats"]
    print("browser_budget engine_ms=%.1f quantum_ms=%.2f base_latency_ms=%.1f" % (res["budget"]["engine"], res["budget"]["quantum"], res["budget"]["baseLatency"]))
    # Compute per frame, three ways, on the same train.
    wav = os.path.join(out, "bursts.wav"); raw = os.path.join(out, "bursts.f32")
    subprocess.run(["sox", wav, "-t", "f32", raw], check=True)
    native = subprocess.run([os.path.join(ROOT, "build", "tests", "capi_frames"), str(args.rate)], stdin=open(raw, "rb"),
                            capture_output=True, text=True, check=True).stderr
    node = subprocess.run(["node", "--input-type=module", "-e", NODE_COST % {"root": ROOT, "raw": raw, "rate": args.rate}],
                          capture_output=True, text=True, check=True).stdout
    nat_ms = float(native.split("compute_mean_ms=")[1].split()[0]); node_ms = float(node.split("compute_mean_ms=")[1].split()[0])
    print("browser_compute worklet_ms_per_frame=%.3f worklet_headroom=%.0fx node_wasm_ms_per_frame=%.3f native_ms_per_frame=%.3f wasm_over_native=%.2f frames=%d"
          % (st["computeMsPerFrame"], (1000 / 60) / st["computeMsPerFrame"], node_ms, nat_ms, node_ms / nat_ms, st["frames"]))
    return 0

NODE_COST = """
import fs from "node:fs";
import { Core, Stream } from "%(root)s/js/src/core.js";
const core = await Core.create(fs.readFileSync("%(root)s/js/dist/speechface.wasm"));
const model = core.loadModel(fs.readFileSync("%(root)s/js/dist/stem-pooled.sfm"));
const b = fs.readFileSync("%(raw)s"); const x = new Float32Array(b.buffer, b.byteOffset, b.byteLength / 4);
const s = new Stream(model, %(rate)d);
for (let i = 0; i < x.length; i += 4096) { s.push(x.subarray(i, i + 4096)); while (s.pop()); }
s.finish(); while (s.pop());
console.log("compute_mean_ms=" + s.stats().computeMeanMs);
"""

if __name__ == "__main__":
    sys.exit(main())
