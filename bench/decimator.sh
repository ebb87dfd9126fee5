#!/usr/bin/env bash
# The stream's way down to 16 kHz, a baseline revision (speexdsp quality 8 at every rate) beside this
# tree (dsp::Decimator at 44.1 and 48 kHz), in one run:
#   - accuracy: every STEM-E2VA dev utterance (62, three speakers) brought to 44.1 and 48 kHz by sox
#     (32-bit float), through `speechface live --input` (the built-in model, as fast as possible) of
#     each build; aperture r (aperture_mm against the EMA's UL_z - LL_z at the frame's pose time) over
#     the utterance's speech frames (energy above its peak - 30 dB), the mean over utterances; the
#     16 kHz originals beside them (no resampler: both builds must agree there);
#   - CPU: bench_kernels' BM_ResampleTo16k, speexdsp q8 and the decimator on 512-sample blocks of real
#     speech, the median of 5 repetitions each, and their ratio;
#   - delay: what each build's `live` budget says for the resampler.
# Prints Markdown; bench/RESULTS.md section 4c quotes it.
#   bash bench/decimator.sh [REV]     default REV f1a1b5f (the last speexdsp-only revision)
set -euo pipefail
cd "$(dirname "$0")/.."
REV="${1:-f1a1b5f}"
DATA="$(realpath "${SPEECHFACE_DATA:-../shared/data}")"
OUT=bench/out/decimator; mkdir -p "$OUT"
git worktree remove --force "$OUT/src" 2>/dev/null || rm -rf "$OUT/src"
git worktree add --detach "$OUT/src" "$REV" >/dev/null 2>&1
cmake -S "$OUT/src" -B "$OUT/build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$OUT/build" --target speechface >/dev/null
cmake --build build --target speechface bench_kernels >/dev/null
for rate in 44100 48000; do
  mkdir -p "$OUT/$rate"
  for m in "$DATA"/stem-e2va/{CXY,DPM,JJW}-dev.tsv; do
    tail -n +2 "$m" | while IFS=$'\t' read -r utt audio _; do
      [ -s "$OUT/$rate/$utt.wav" ] || sox -V1 "$DATA/stem-e2va/$audio" -r "$rate" -e floating-point -b 32 "$OUT/$rate/$utt.wav"
    done
  done
done
echo "rev=$(git rev-parse --short "$REV") current=$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!bench' || echo +changes)"
/usr/bin/python3 - "$OUT" "$DATA" "$(git rev-parse --short "$REV")" <<'PY'
import csv, json, math, os, re, subprocess, sys
out, data, rev = sys.argv[1:4]
tools = {"baseline": os.path.join(out, "build/cli/speechface"), "current": "build/cli/speechface"}
FPS = 60.0

def truth(path, n):
    rows = list(csv.DictReader(open(path)))
    t = [float(r["time_s"]) for r in rows]; a = [float(r["UL_z"]) - float(r["LL_z"]) for r in rows]
    res, j = [], 0
    for k in range(n):
        x = k / FPS
        while j + 1 < len(t) and t[j + 1] < x: j += 1
        if j + 1 >= len(t): res.append(a[-1]); continue
        w = (x - t[j]) / (t[j + 1] - t[j]) if t[j + 1] > t[j] else 0.0
        res.append(a[j] * (1 - w) + a[j + 1] * w)
    return res

def pearson(x, y):
    n = len(x); mx = sum(x) / n; my = sum(y) / n
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y))
    sxx = sum((a - mx) ** 2 for a in x); syy = sum((b - my) ** 2 for b in y)
    return sxy / math.sqrt(sxx * syy)

utts = []
for spk in ("CXY", "DPM", "JJW"):
    for r in csv.DictReader(open(os.path.join(data, "stem-e2va", spk + "-dev.tsv")), delimiter="\t"):
        utts.append((spk, r["utt"], os.path.join(data, "stem-e2va", r["audio"]), os.path.join(data, "stem-e2va", r["trajectory"])))
scores, delay = {}, {}
for side, tool in tools.items():
    for rate in (16000, 44100, 48000):
        rs = []
        for spk, utt, wav16, ema in utts:
            wav = wav16 if rate == 16000 else os.path.join(out, str(rate), utt + ".wav")
            p = subprocess.run([tool, "live", "--input", wav, "--sink", "jsonl", "--out", os.path.join(out, "f.jsonl")],
                               capture_output=True, text=True, check=True)
            m = re.search(r"resampler ([0-9.]+) ms", p.stderr)
            delay[(side, rate)] = float(m.group(1)) if m else 0.0
            frames = [json.loads(l) for l in open(os.path.join(out, "f.jsonl"))]
            ap = [f["aperture_mm"] for f in frames]; e = [f["energy_db"] for f in frames]
            tr = truth(ema, len(ap)); peak = max(e)
            idx = [i for i in range(len(ap)) if e[i] > peak - 30]
            rs.append(pearson([ap[i] for i in idx], [tr[i] for i in idx]))
        scores[(side, rate)] = sum(rs) / len(rs)
print("\n| input | resampler (%s / current) | delay ms (%s / current) | aperture r %s | aperture r current | current - %s |" % (rev, rev, rev, rev))
print("|---|---|---|---|---|---|")
for rate in (16000, 44100, 48000):
    b, c = scores[("baseline", rate)], scores[("current", rate)]
    kind = "none / none" if rate == 16000 else "speexdsp q8 / dsp::Decimator"
    print("| %.1f kHz | %s | %.1f / %.1f | %.4f | %.4f | %+.4f |" % (rate / 1000, kind, delay[("baseline", rate)], delay[("current", rate)], b, c, c - b))
print("\n(%d dev utterances, the mean of per-utterance r over speech frames; built-in model; `live --input`)" % len(utts))
PY
./build/bench/bench_kernels --benchmark_filter=ResampleTo16k --benchmark_repetitions=5 --benchmark_format=json 2>/dev/null >"$OUT/kernels.json"
/usr/bin/python3 - "$OUT/kernels.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
med = {}
for b in d["benchmarks"]:
    if b.get("aggregate_name") == "median":
        rate, ours = [int(x.split(":")[1]) for x in b["run_name"].split("/")[1:3]]
        med[(rate, ours)] = b["cpu_us_per_audio_s"]
print("\nCPU per second of audio, 512-sample blocks of real speech, median of 5 (bench_kernels BM_ResampleTo16k; %s, %s)\n" % (d["context"].get("cpu_model", "?"), d["context"]["host_name"]))
print("| input | speexdsp q8 us | dsp::Decimator us | decimator / speexdsp |")
print("|---|---|---|---|")
for rate in (44100, 48000):
    print("| %.1f kHz | %.1f | %.1f | %.3f |" % (rate / 1000, med[(rate, 0)], med[(rate, 1)], med[(rate, 1)] / med[(rate, 0)]))
PY
git worktree remove --force "$OUT/src" >/dev/null 2>&1 || true
