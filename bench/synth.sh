#!/usr/bin/env bash
# `speechface synth` as a user runs it, side by side in one run: one 10-minute file at process level
# (CPU seconds of the whole process: decode, analysis, synthesis, CSV) with a speaker model, and a batch
# over the corpus with --jobs 1 and 2. Appends key=value lines to bench/out/synth.txt (report.py
# section 10). BENCH_SMOKE=1: 30 s and the CXY dev set.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=bench/out
SMOKE="${BENCH_SMOKE:-0}"
mkdir -p "$OUT"
SPEECHFACE_DATA="${SPEECHFACE_DATA:-$(realpath ../shared/data 2>/dev/null || echo ../shared/data)}"
: > "$OUT/synth.txt"
SFB=./build/engine/cli/speechface
CW=$($SFB train --manifest "$SPEECHFACE_DATA/stem-e2va/CXY-all.tsv" --out "$OUT/cxy.sfm" 2>&1 | grep -o '([0-9]* codewords' | grep -o '[0-9]*')
LONG_S=600; [ "$SMOKE" = 1 ] && LONG_S=30
LIST=(); for i in 1 2 3; do for f in "$SPEECHFACE_DATA"/stem-e2va/audio/CXY*.wav; do LIST+=("$f"); done; done
sox "${LIST[@]}" "$OUT/long.wav" trim 0 "$LONG_S"
LONG_S=$(soxi -D "$OUT/long.wav")  # what the file holds
for rep in 1 2 3; do
  /usr/bin/time -f "%e %U %S" -o "$OUT/time.txt" $SFB synth --model "$OUT/cxy.sfm" --audio "$OUT/long.wav" --out "$OUT/long.csv" 2>/dev/null
  read -r WALL USR SYS < "$OUT/time.txt"
  echo "mode=process rep=$rep audio_s=$LONG_S codewords=$CW wall_s=$WALL cpu_s=$(python3 -c "print($USR + $SYS)") x_realtime_cpu=$(python3 -c "print('%.0f' % ($LONG_S / ($USR + $SYS)))")" >> "$OUT/synth.txt"
done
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

