#!/usr/bin/env bash
# The live and test-suite figures quoted in README.md ("Live", "Tests") and docs/RELIABILITY.md, each
# printed by this script:
#   1. `speechface demo`: its latency budget and summary (built-in speech, paced, 22 050 Hz);
#   2. one live stream through JACK at 48 kHz (dummy backend, PortAudio, 20 s of real speech): CPU of
#      the process (user + system over wall time), idle wake-ups per second, budget, summary;
#   3. a paced 10-minute run of `live --input FILE --realtime`: frames, drops, xruns, CPU, peak RSS
#      (FIGURES_LONG=0 skips it: it takes ten minutes);
#   4. test counts: ctest per build (Release, ASan), the TSan stage's binaries, the fuzz targets.
# Run after scripts/ci/setup.sh (and scripts/test.sh for the sanitizer builds' counts).
set -euo pipefail
cd "$(dirname "$0")/../.."
CLI=./build/cli/speechface
DATA="${SPEECHFACE_DATA:-../shared/data}"
TMP=$(mktemp -d /tmp/speechface-figures-XXXXXX)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$TMP"' EXIT

cpu_of() {  # command... -> prints "cpu_pct wall_s peak_rss_mb" of the command (its stderr to $TMP/err)
  /usr/bin/time -f "%U %S %e %M" -o "$TMP/time" "$@" > "$TMP/out" 2> "$TMP/err" || true
  awk '{ printf "%.2f %.1f %.0f\n", 100 * ($1 + $2) / $3, $3, $4 / 1024 }' "$TMP/time"
}

echo "## 1. demo"
"$CLI" demo --out "$TMP/demo.csv" --svg "$TMP/demo.svg" --controls-svg "$TMP/demo-c.svg" 2>&1 | grep -E "built-in speech|latency budget|summary"

echo "## 2. one live stream through JACK (dummy, 48 kHz, PortAudio, 20 s)"
sox "$DATA/stem-e2va/audio/CXYFNE10.wav" "$DATA/stem-e2va/audio/CXYFNE11.wav" "$DATA/stem-e2va/audio/CXYFNE12.wav" \
  "$DATA/stem-e2va/audio/DPMNE10.wav" "$DATA/stem-e2va/audio/JJWMNE10.wav" -r 48000 "$TMP/speech48.wav"
SERVER="sffigures$$"
JACK_NO_AUDIO_RESERVATION=1 jackd -n "$SERVER" --no-realtime -d dummy -r 48000 -p 256 > "$TMP/jackd.log" 2>&1 &
for _ in $(seq 100); do jack_lsp -s "$SERVER" >/dev/null 2>&1 && break; sleep 0.1; done
export JACK_DEFAULT_SERVER="$SERVER"
./build/tests/jack_player "$TMP/speech48.wav" sffigmic 0.3 > "$TMP/player.log" 2>&1 &
sleep 0.5
read -r CPU WALL RSS < <(cpu_of "$CLI" live --backend portaudio --device sffigmic --duration 20 --out "$TMP/live.csv")
grep -E "latency budget|summary" "$TMP/err"
WAKE=$(grep -o "idle wake-ups analysis [0-9]*, sink [0-9]*" "$TMP/err" | grep -o "[0-9]*" | paste -sd' ')
read -r WA WS <<< "$WAKE"
echo "one stream: CPU ${CPU} % of one core over ${WALL} s (user + system), peak RSS ${RSS} MB;" \
     "idle wake-ups per second: analysis $(awk -v a="$WA" -v t="$WALL" 'BEGIN{printf "%.0f", a/t}'), sink $(awk -v a="$WS" -v t="$WALL" 'BEGIN{printf "%.0f", a/t}')"
wait %2 2>/dev/null || true
kill %1 2>/dev/null || true; wait %1 2>/dev/null || true
unset JACK_DEFAULT_SERVER

if [ "${FIGURES_LONG:-1}" = 1 ]; then
  echo "## 3. a paced 10-minute run (live --input --realtime)"
  LIST=()
  for i in 1 2; do for f in "$DATA"/stem-e2va/audio/CXY*.wav "$DATA"/stem-e2va/audio/DPM*.wav; do LIST+=("$f"); done; done
  sox "${LIST[@]}" "$TMP/long.wav" trim 0 600
  echo "input: $(soxi -D "$TMP/long.wav") s"
  read -r CPU WALL RSS < <(cpu_of "$CLI" live --input "$TMP/long.wav" --realtime --out "$TMP/long.csv")
  grep -E "summary" "$TMP/err"
  echo "ten minutes: $(($(wc -l < "$TMP/long.csv") - 1)) frames written; CPU ${CPU} % of one core over ${WALL} s; peak RSS ${RSS} MB"
fi

echo "## 4. test counts"
for b in build build-asan; do
  [ -d "$b" ] && echo "$b: $(cd "$b" && ctest -N | grep -o 'Total Tests: [0-9]*')"
done
if [ -x build-tsan/tests/live_tests ]; then
  echo "build-tsan: live_tests $(build-tsan/tests/live_tests --gtest_list_tests | grep -c '^  '), queue_tests $(build-tsan/tests/queue_tests --gtest_list_tests | grep -c '^  ')"
fi
T=$(grep -o 'FUZZ_TARGETS:-[a-z ]*' scripts/ci/fuzz.sh | cut -d- -f2)
echo "fuzz targets: $(wc -w <<< "$T") ($T)"
