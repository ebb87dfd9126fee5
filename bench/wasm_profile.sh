#!/usr/bin/env bash
# Where a wasm frame's time goes: the same build as js/dist with function names kept (emcc
# --profiling-funcs, build-wasm-prof/), 30 s of a STEM-E2VA utterance at 48 kHz (sox, looped) through
# core.js's analyze() in Node under --cpu-prof, then each function's share of the self time of the
# engine's calls. Prints Markdown; docs/BROWSER.md and the issue 48 note quote it.
#   bash bench/wasm_profile.sh      (after scripts/build-wasm.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
export NODE_PATH=/usr/share/nodejs${NODE_PATH:+:$NODE_PATH}
DATA="$(realpath "${SPEECHFACE_DATA:-../shared/data}")"
OUT=bench/out/wasm-profile; rm -rf "$OUT"; mkdir -p "$OUT"
emcmake cmake -S . -B build-wasm-prof -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPEECHFACE_SOURCE_DEPS="$PWD/build-wasm/deps" \
  -DSPEECHFACE_WASM_PROFILING=ON >/dev/null
cmake --build build-wasm-prof >/dev/null
src="$DATA/stem-e2va/audio/CXYFNE11.wav"
sox -V1 $(for i in $(seq 10); do echo "$src"; done) -r 48000 -e floating-point -b 32 -t raw "$OUT/in.f32"
cat >"$OUT/run.mjs" <<'JS'
import fs from "node:fs";
const [repo, wasm, raw] = process.argv.slice(2);
const { Core, analyze } = await import(repo + "/js/src/core.js");
const core = await Core.create(fs.readFileSync(wasm));
const model = core.loadModel(fs.readFileSync(repo + "/js/dist/stem-pooled.sfm"));
const b = fs.readFileSync(raw), x = new Float32Array(b.buffer, b.byteOffset, b.byteLength / 4);
analyze(model, x.subarray(0, 48000), 48000);  // warm-up: compiled before the profile counts
const t0 = performance.now();
const frames = analyze(model, x, 48000);
console.log(`frames=${frames.length} audio_s=${(x.length / 48000).toFixed(1)} ms_per_frame=${((performance.now() - t0) / frames.length).toFixed(4)}`);
JS
(cd "$OUT" && node --cpu-prof --cpu-prof-interval 100 run.mjs "$PWD/../../.." "$PWD/../../../build-wasm-prof/wasm/speechface.wasm" in.f32)
/usr/bin/python3 - "$OUT"/*.cpuprofile <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
nodes = {n["id"]: n for n in p["nodes"]}
dt = {}
for sid, d in zip(p["samples"], p["timeDeltas"]):
    dt[sid] = dt.get(sid, 0) + d
self_us = {}
for sid, us in dt.items():
    cf = nodes[sid]["callFrame"]
    name = cf["functionName"] or "(anonymous)"
    kind = "wasm" if cf["url"].startswith("wasm://") else ("js" if cf["url"] else name)
    self_us[(kind, name)] = self_us.get((kind, name), 0) + us
total = sum(v for (k, _), v in self_us.items() if k in ("wasm", "js"))
print("\n| where | function | share of the engine's time |\n|---|---|---|")
for (kind, name), us in sorted(self_us.items(), key=lambda kv: -kv[1])[:18]:
    if kind not in ("wasm", "js"): continue
    print("| %s | `%s` | %.1f %% |" % (kind, name[:90], 100.0 * us / total))
PY
