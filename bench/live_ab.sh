#!/usr/bin/env bash
# bench_live of a baseline revision beside this tree's, ABBA at each point (neither build always
# first), and the current / baseline ratios: what bench/run.sh section 4b measures, at chosen points
# only (minutes instead of the whole bench). Prints the runs and a ratio table in Markdown; bench/report.py
# puts its last run (bench/out/live-ab/) in bench/RESULTS.md section 4b.
#   bash bench/live_ab.sh REV [K:STREAMS[:RATE] ...]     default points 20:800 256:800 (16 kHz); 10 s each run
set -euo pipefail
cd "$(dirname "$0")/.."
REV="${1:?usage: bench/live_ab.sh REV [K:STREAMS ...]}"; shift
if [ $# -eq 0 ]; then POINTS=(20:800 256:800); else POINTS=("$@"); fi
SECS="${LIVE_AB_SECONDS:-10}"
DATA="$(realpath "${SPEECHFACE_DATA:-../shared/data}")"
OUT=bench/out/live-ab; mkdir -p "$OUT"
git worktree remove --force "$OUT/src" 2>/dev/null || rm -rf "$OUT/src"
git worktree add --detach "$OUT/src" "$REV" >/dev/null 2>&1
cmake -S "$OUT/src" -B "$OUT/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPEECHFACE_BENCH_DATA_DIR="$DATA" >/dev/null
cmake --build "$OUT/build" --target bench_live >/dev/null
cmake --build build --target bench_live >/dev/null
run() {  # side K N RATE
  local b=./build/bench/bench_live m=models/builtin/stem-pooled.sfm
  [ "$1" = baseline ] && b="$OUT/build/bench/bench_live" m="$OUT/src/models/builtin/stem-pooled.sfm"
  "$b" scale --streams "$3" --seconds "$SECS" --candidates "$2" --rate "$4" --model "$m" --audio "$DATA/stem-e2va/audio/CXYFNE10.wav" |
    sed "s/^/$1 rate=$4 /"
}
: > "$OUT/runs.txt"
echo "rev=$(git rev-parse --short "$REV") current=$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!bench' || echo +changes) seconds=$SECS" > "$OUT/meta.txt"
for p in "${POINTS[@]}"; do
  IFS=: read -r k n rate <<<"$p"
  for side in baseline current current baseline; do run $side $k $n "${rate:-16000}" | tee -a "$OUT/runs.txt"; done
done
git worktree remove --force "$OUT/src" >/dev/null 2>&1 || true
python3 - "$OUT/runs.txt" "$(git rev-parse --short "$REV")" <<'PY'
import sys
rows = []
for line in open(sys.argv[1]):
    side, rest = line.split(" ", 1)
    kv = {}
    for t in rest.split():
        if "=" in t:
            key, v = t.split("=", 1)
            kv.setdefault(key, v)  # the first rate= (this script's; a newer bench_live prints it again)
    kv["side"] = side; rows.append(kv)
print("\n| input Hz | softmax K | streams | CPU cores current / %s | service p99 (all frames) current / %s | audio drops (current, baseline) | latency p50 ms (current, baseline) |" % (sys.argv[2], sys.argv[2]))
print("|---|---|---|---|---|---|---|")
for rate, k, n in sorted({(int(r["rate"]), int(r["candidates"]), int(r["streams"])) for r in rows}):
    sel = lambda s: [r for r in rows if r["side"] == s and int(r["rate"]) == rate and int(r["candidates"]) == k and int(r["streams"]) == n]
    mean = lambda s, f: sum(float(r[f]) for r in sel(s)) / len(sel(s))
    drops = lambda s: sum(int(r["audio_drops"]) for r in sel(s))
    print("| %d | %d | %d | %.3f | %.3f | %d, %d | %.2f, %.2f |" % (rate, k, n, mean("current", "cpu_cores") / mean("baseline", "cpu_cores"),
          mean("current", "service_p99_all_ms") / mean("baseline", "service_p99_all_ms"), drops("current"), drops("baseline"),
          mean("current", "latency_p50_ms"), mean("baseline", "latency_p50_ms")))
PY
