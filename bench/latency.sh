#!/usr/bin/env bash
# Latency measured from outside (speechface latency): tone bursts through a JACK dummy server of the
# command's own into the live engine, at JACK periods 64-512 and 48 kHz through PortAudio and RtAudio,
# at live's default and --low-latency settings, plus 16 and 44.1 kHz at period 256. Writes one JSON
# object per run to bench/out/latency.jsonl and histograms bench/latency-48k-*.svg (report.py makes
# the table in bench/RESULTS.md). BENCH_SMOKE=1: two short runs. About 25 minutes in full.
#   bash bench/latency.sh repeat RATE PERIOD BACKEND default|low-latency N
# runs one point N times into bench/out/latency-repeat.jsonl and prints each run's p50 / p99 / max and
# xruns: the spread at a period where this VM's jackd misses deadlines.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=bench/out
mkdir -p "$OUT"
CLI=./build/cli/speechface
SMOKE="${BENCH_SMOKE:-0}"
BURSTS=100; [ "$SMOKE" = 1 ] && BURSTS=5
if [ "${1:-}" = repeat ]; then
  : > "$OUT/latency-repeat.jsonl"
  for i in $(seq "$6"); do
    flags=(--jack-dummy --rate "$2" --period "$3" --backend "$4" --bursts "$BURSTS" --json)
    [ "$5" = low-latency ] && flags+=(--low-latency)
    "$CLI" latency "${flags[@]}" 2> "$OUT/latency-last.log" | tee -a "$OUT/latency-repeat.jsonl" | python3 -c "
import json, sys
r = json.load(sys.stdin)
late = sorted(r['latencies_ms'])[-4:]
print('run $i: $2 Hz, period $3, $4, $5: p50 %.1f ms, p99 %.1f ms, max %.1f ms, budget %.1f ms, xruns JACK %d / device %d; %d bursts, the four latest %s ms'
      % (r['p50_ms'], r['p99_ms'], r['max_ms'], r['budget_ms'], r['xruns_jack'], r['xruns_device'], r['detected'],
         ' '.join('%.1f' % v for v in late)))"
  done
  exit 0
fi
: > "$OUT/latency.jsonl"
run() {  # rate period backend setting [svg]
  local flags=(--jack-dummy --rate "$1" --period "$2" --backend "$3" --bursts "$BURSTS" --json)
  [ "$4" = low-latency ] && flags+=(--low-latency)
  [ -n "${5:-}" ] && flags+=(--svg "$5")
  echo "bench: latency $1 Hz, period $2, $3, $4" >&2
  if ! "$CLI" latency "${flags[@]}" >> "$OUT/latency.jsonl" 2> "$OUT/latency-last.log"; then
    echo "{\"rate_hz\": $1, \"period_frames\": $2, \"backend\": \"$3\", \"low_latency\": $([ "$4" = low-latency ] && echo true || echo false), \"error\": \"see latency-last.log\"}" >> "$OUT/latency.jsonl"
    cat "$OUT/latency-last.log" >&2
  fi
}
if [ "$SMOKE" = 1 ]; then
  run 48000 256 portaudio default "$OUT/latency-48k-default.svg"
  run 48000 64 rtaudio low-latency
  exit 0
fi
for backend in portaudio rtaudio; do
  for period in 64 128 256 512; do
    for setting in default low-latency; do
      svg=""
      [ "$backend" = portaudio ] && [ "$period" = 256 ] && [ "$setting" = default ] && svg=bench/latency-48k-default.svg
      [ "$backend" = portaudio ] && [ "$period" = 64 ] && [ "$setting" = low-latency ] && svg=bench/latency-48k-low-latency.svg
      run 48000 "$period" "$backend" "$setting" "$svg"
    done
  done
done
for rate in 16000 44100; do
  for setting in default low-latency; do run "$rate" 256 portaudio "$setting"; done
done
