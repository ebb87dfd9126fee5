#!/usr/bin/env bash
# `speechface synth` as a user runs it, side by side in one run: one 10-minute file at process level
# (CPU seconds of the whole process: decode, analysis, synthesis, CSV) with a speaker model, and a batch
# over the corpus with --jobs 1 and 2. Appends key=value lines to bench/out/synth.txt (report.py
# section 10). BENCH_SMOKE=1: 30 s and the CXY dev set. SYNTH_BASELINE_REV=<git revision>: also
# builds that revision's CLI (in bench/out/baseline) and times it on the same file, rep by rep
# interleaved with this one (the before / after of a change, side by side in one run).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=bench/out
SMOKE="${BENCH_SMOKE:-0}"
mkdir -p "$OUT"
SPEECHFACE_DATA="${SPEECHFACE_DATA:-$(realpath ../shared/data 2>/dev/null || echo ../shared/data)}"
: > "$OUT/synth.txt"
SFB=./build/cli/speechface
CW=$($SFB train --manifest "$SPEECHFACE_DATA/stem-e2va/CXY-all.tsv" --out "$OUT/cxy.sfm" 2>&1 | grep -o '([0-9]* codewords' | grep -o '[0-9]*')
LONG_S=600; [ "$SMOKE" = 1 ] && LONG_S=30
LIST=(); for i in 1 2 3; do for f in "$SPEECHFACE_DATA"/stem-e2va/audio/CXY*.wav; do LIST+=("$f"); done; done
sox "${LIST[@]}" "$OUT/long.wav" trim 0 "$LONG_S"
LONG_S=$(soxi -D "$OUT/long.wav")  # what the file holds
BASE_BIN=""
if [ -n "${SYNTH_BASELINE_REV:-}" ]; then
  rm -rf "$OUT/baseline"
  git worktree remove --force "$OUT/baseline-src" 2>/dev/null || rm -rf "$OUT/baseline-src"
  git worktree add --detach "$OUT/baseline-src" "$SYNTH_BASELINE_REV" >/dev/null 2>&1
  cmake -S "$OUT/baseline-src" -B "$OUT/baseline" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$OUT/baseline" --target speechface >/dev/null
  BASE_BIN="$OUT/baseline/cli/speechface"  # engine/cli/ before the CLI moved to the top level
  [ -x "$BASE_BIN" ] || BASE_BIN="$OUT/baseline/engine/cli/speechface"
  BASE_REV=$(git rev-parse --short "$SYNTH_BASELINE_REV")
  # Its own model of the same corpus (an older build may not read this one's file format).
  $BASE_BIN train --manifest "$SPEECHFACE_DATA/stem-e2va/CXY-all.tsv" --out "$OUT/cxy-baseline.sfm" >/dev/null 2>&1
fi
time_process() {  # mode bin rep [rev]
  local model="$OUT/cxy.sfm"; [ -n "${4:-}" ] && model="$OUT/cxy-baseline.sfm"
  /usr/bin/time -f "%e %U %S" -o "$OUT/time.txt" "$2" synth --model "$model" --audio "$OUT/long.wav" --out "$OUT/long-$1.csv" 2>/dev/null
  read -r WALL USR SYS < "$OUT/time.txt"
  echo "mode=$1 rep=$3 ${4:+rev=$4 }audio_s=$LONG_S codewords=$CW wall_s=$WALL cpu_s=$(python3 -c "print($USR + $SYS)") x_realtime_cpu=$(python3 -c "print('%.0f' % ($LONG_S / ($USR + $SYS)))")" >> "$OUT/synth.txt"
}
for rep in 1 2 3 4 5; do
  time_process process "$SFB" $rep
  [ -n "$BASE_BIN" ] && time_process baseline "$BASE_BIN" $rep "$BASE_REV"
done
if [ -n "$BASE_BIN" ]; then  # the same frames: the CSVs are compared byte for byte
  if cmp -s "$OUT/long-process.csv" "$OUT/long-baseline.csv"; then echo "mode=compare same_csv=yes" >> "$OUT/synth.txt"
  else echo "mode=compare same_csv=no" >> "$OUT/synth.txt"; fi
  git worktree remove --force "$OUT/baseline-src" >/dev/null 2>&1 || true
fi
BATCH_MAN="$SPEECHFACE_DATA/stem-e2va/all.tsv"; [ "$SMOKE" = 1 ] && BATCH_MAN="$SPEECHFACE_DATA/stem-e2va/CXY-dev.tsv"
BATCH_AUDIO_S=$(python3 - "$BATCH_MAN" <<'PY'
import csv, os, sys, wave
m = sys.argv[1]; base = os.path.dirname(m); total = 0.0
for r in csv.DictReader(open(m), delimiter="\t"):
    w = wave.open(os.path.join(base, r["audio"])); total += w.getnframes() / w.getframerate()
print("%.1f" % total)
PY
)
N_FILES=$(($(wc -l < "$BATCH_MAN") - 1))
for jobs in 1 2; do
  rm -rf "$OUT/batch"
  /usr/bin/time -f "%e %U %S" -o "$OUT/time.txt" $SFB synth --model "$OUT/cxy.sfm" --manifest "$BATCH_MAN" --out-dir "$OUT/batch" --jobs $jobs 2>/dev/null || true
  read -r WALL USR SYS < "$OUT/time.txt"
  echo "mode=batch jobs=$jobs files=$N_FILES audio_s=$BATCH_AUDIO_S wall_s=$WALL cpu_s=$(python3 -c "print($USR + $SYS)") files_per_s=$(python3 -c "print('%.1f' % ($N_FILES / $WALL))") x_realtime_wall=$(python3 -c "print('%.0f' % ($BATCH_AUDIO_S / $WALL))")" >> "$OUT/synth.txt"
done

