#!/usr/bin/env bash
# Runs every benchmark and writes bench/RESULTS.md and bench/*.svg (raw outputs in bench/out/).
# BENCH_SMOKE=1: a short smoke of each (CI); the tables it writes are then not figures to quote.
# BENCH_SKIP_LATENCY=1: leave out bench/latency.sh (25 minutes) and report its last bench/out/latency.jsonl.
# BENCH_ONLY="offline jack ...": run only these sections (machine kernels offline live jack latency serve
# synth call) and report the others' last raw outputs in bench/out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/ci/setup.sh >/dev/null
B=./build/bench
OUT=bench/out
SMOKE="${BENCH_SMOKE:-0}"
mkdir -p "$OUT"
export SPEECHFACE_DATA="${SPEECHFACE_DATA:-$(realpath ../shared/data 2>/dev/null || echo ../shared/data)}"
want() { [ -z "${BENCH_ONLY:-}" ] || [[ " $BENCH_ONLY " == *" $1 "* ]]; }

if want machine; then
echo "bench: machine" >&2
{ grep -m1 "model name" /proc/cpuinfo; echo "cores: $(nproc)"; free -g | awk '/Mem:/{print "memory_gib: "$2}';
  . /etc/os-release; echo "os: $PRETTY_NAME"; g++ --version | head -1; echo "date: $(date -u +%F)"; } > "$OUT/machine.txt"
fi

if want kernels; then
echo "bench: kernels (Google Benchmark)" >&2
if [ "$SMOKE" = 1 ]; then KARGS=(--benchmark_min_time=0.01 --benchmark_filter='/(1024|16384)/20|Lpc|Analyze|Causal|Rebuild');
else
  # Five repetitions of each, in random order across benchmarks (a kernel and its floor then share the
  # machine's slow and fast spells), reported as their median.
  KARGS=(--benchmark_min_time=0.2 --benchmark_repetitions=5 --benchmark_enable_random_interleaving=true
         --benchmark_report_aggregates_only=true)
fi
$B/bench_kernels "${KARGS[@]}" --benchmark_out="$OUT/kernels.json" --benchmark_out_format=json >/dev/null
fi

if want offline; then
echo "bench: offline throughput, training, accuracy against latency" >&2
$B/bench_offline throughput > "$OUT/offline.txt"
$B/bench_offline train >> "$OUT/offline.txt"
if [ "$SMOKE" != 1 ]; then $B/bench_offline accuracy >> "$OUT/offline.txt"; fi
fi

if want live; then
echo "bench: live memory and scale" >&2
: > "$OUT/live.txt"
for n in 1 100; do $B/bench_live rss --streams $n >> "$OUT/live.txt"; done
if [ "$SMOKE" = 1 ]; then SWEEP="10"; SECS=2; else SWEEP="1 50 100 200 300 400 500 600 700 800"; SECS=10; fi
for k in 20 256; do
  for n in $SWEEP; do $B/bench_live scale --streams $n --seconds $SECS --candidates $k >> "$OUT/live.txt"; done
done
if [ "$SMOKE" = 1 ]; then PSWEEP="10"; else PSWEEP="300 400 500"; fi  # independent sources, near the edge
for n in $PSWEEP; do $B/bench_live scale --streams $n --seconds $SECS --candidates 20 --phases 16 >> "$OUT/live.txt"; done
# The rates real microphones and calls use (44.1 and 48 kHz: the resampler path), at the default K.
if [ "$SMOKE" = 1 ]; then RSWEEP="10"; else RSWEEP="100 200 400 800"; fi
for rate in 44100 48000; do
  for n in $RSWEEP; do $B/bench_live scale --streams $n --seconds $SECS --candidates 20 --rate $rate >> "$OUT/live.txt"; done
done
# SYNTH_BASELINE_REV=<rev>: that revision's bench_live beside this one near the edge, run by run interleaved
# (lines ab=baseline / ab=current; report.py section 4b), each with its own tree's built-in model (the
# same codebook; an older build may not read this one's file format).
if [ -n "${SYNTH_BASELINE_REV:-}" ] && [ "$SMOKE" != 1 ]; then
  LB="$OUT/baseline-live"; LBS="$OUT/baseline-live-src"
  git worktree remove --force "$LBS" 2>/dev/null || rm -rf "$LBS"
  git worktree add --detach "$LBS" "$SYNTH_BASELINE_REV" >/dev/null 2>&1
  cmake -S "$LBS" -B "$LB" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSPEECHFACE_BENCH_DATA_DIR="$SPEECHFACE_DATA" >/dev/null
  cmake --build "$LB" --target bench_live >/dev/null
  REV=$(git rev-parse --short "$SYNTH_BASELINE_REV")
  baseline() {
    $LB/bench/bench_live scale --streams $2 --seconds $SECS --candidates $1 \
      --model "$LBS/models/builtin/stem-pooled.sfm" --audio "$SPEECHFACE_DATA/stem-e2va/audio/CXYFNE10.wav" | sed "s/^/ab=baseline rev=$REV /" >> "$OUT/live.txt"
  }
  current() { $B/bench_live scale --streams $2 --seconds $SECS --candidates $1 | sed "s/^/ab=current /" >> "$OUT/live.txt"; }
  # ABBA at each point, so that neither build always runs first: with the baseline always first, the
  # order moved a point's figures more than the builds did (issue 11's notes; by hand, ABBA).
  for point in "20 600" "20 800" "256 300" "256 500" "256 800"; do
    set -- $point
    baseline $1 $2; current $1 $2; current $1 $2; baseline $1 $2
  done
  git worktree remove --force "$LBS" >/dev/null 2>&1 || true
fi
fi

if want jack; then
echo "bench: capture-to-emit through JACK (dummy backend)" >&2
: > "$OUT/jack.txt"
if command -v jackd >/dev/null; then
  WAV="$OUT/speech-20s.wav"
  python3 - "$SPEECHFACE_DATA" "$WAV" <<'PY'
import sys, wave
data, out = sys.argv[1], sys.argv[2]
w = wave.open(out, "wb"); w.setnchannels(1); w.setsampwidth(2); w.setframerate(16000)
for u in ["CXYFNE10", "CXYFNE11", "CXYFNE12", "DPMNE10", "DPMNE11", "JJWMNE10", "JJWMNE11"]:
    r = wave.open(f"{data}/stem-e2va/audio/{u}.wav"); w.writeframes(r.readframes(r.getnframes()))
w.close()
PY
  # name period flags (--low-latency: the preset, its built-in 20 ms twin and 64-frame block)
  for setting in "default 256 --block=256" "low-latency 64 --low-latency"; do
    set -- $setting
    SERVER="sfbench$$"
    JACK_NO_AUDIO_RESERVATION=1 jackd -n "$SERVER" --no-realtime -d dummy -r 16000 -p "$2" > "$OUT/jackd-$1.log" 2>&1 &
    JACKD=$!
    for _ in $(seq 100); do jack_lsp -s "$SERVER" >/dev/null 2>&1 && break; sleep 0.1; done
    export JACK_DEFAULT_SERVER="$SERVER"
    ./build/tests/jack_player "$WAV" sfbenchmic 0.3 > "$OUT/player-$1.log" 2>&1 &
    PLAYER=$!
    sleep 0.5
    DUR=22; [ "$SMOKE" = 1 ] && DUR=3
    ./build/cli/speechface live --backend portaudio --device sfbenchmic \
      "$3" --duration "$DUR" --out "$OUT/frames-$1.csv" 2> "$OUT/live-$1.log" || true
    kill "$PLAYER" 2>/dev/null || true; wait "$PLAYER" 2>/dev/null || true
    kill "$JACKD" 2>/dev/null || true; wait "$JACKD" 2>/dev/null || true
    unset JACK_DEFAULT_SERVER
    echo "setting=$1 period=$2 flags=$3 $(grep -h 'latency budget\|summary' "$OUT/live-$1.log" | tr '\n' ' ')" >> "$OUT/jack.txt"
  done
fi
fi

if want latency; then
echo "bench: latency measured from outside (bench/latency.sh)" >&2
if [ "${BENCH_SKIP_LATENCY:-0}" != 1 ]; then bash bench/latency.sh; fi  # =1 keeps bench/out/latency.jsonl from its own run
fi

if want serve; then
echo "bench: serve (N WebSocket clients in real time)" >&2
if [ "$SMOKE" = 1 ]; then $B/bench_serve --cli ./build/cli/speechface --streams 1,10 --seconds 3 --frames binary > "$OUT/serve.md" 2>/dev/null
else
  $B/bench_serve --cli ./build/cli/speechface --streams 1,50,100,200,400 --seconds 60 --frames binary --live $B/bench_live > "$OUT/serve.md" 2>/dev/null
  # What each lever bought, ABBA against the last main before them (SERVE_BASELINE_REV), and the load
  # through HAProxy (bench/serve_haproxy.sh).
  bash bench/serve_ab.sh "${SERVE_BASELINE_REV:-9dbfd46}" > "$OUT/serve_ab.md"
  bash bench/serve_haproxy.sh > "$OUT/serve_lb.md" 2>/dev/null
fi
fi

if want synth; then
echo "bench: synth at process level (10-minute file) and in batch (all.tsv, 1 and 2 jobs)" >&2
BENCH_SMOKE="$SMOKE" bash bench/synth.sh
fi

if want call; then
echo "bench: the head as a call camera in Chromium, on both cores and on one (bench/call.py)" >&2
rm -f "$OUT/call.md"
python3 bench/call.py >/dev/null
python3 bench/call.py --pin 0 >/dev/null
fi

echo "bench: report" >&2
DEST=bench; [ "$SMOKE" = 1 ] && DEST="$OUT"  # a smoke never overwrites the committed figures
python3 bench/report.py "$OUT" "$DEST"
echo "bench: wrote $DEST/RESULTS.md" >&2
