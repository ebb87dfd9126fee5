#!/usr/bin/env bash
# `speechface serve` before and after a change, side by side in one run: builds REV's CLI (in
# bench/out/serve-ab-build), then loads it and this tree's CLI with the same bench_serve client (N
# WebSocket streams of real speech at 48 kHz, in real time), rep by rep interleaved. Writes the table
# to bench/out/serve-ab.md and prints it.
#   bash bench/serve_ab.sh REV [STREAMS (100,200)] [SECONDS (30)] [REPS (2)]
set -euo pipefail
cd "$(dirname "$0")/.."
REV="${1:?usage: bench/serve_ab.sh REV [STREAMS] [SECONDS] [REPS]}"
STREAMS="${2:-100,200}"
SECONDS_EACH="${3:-30}"
REPS="${4:-2}"
OUT=bench/out
mkdir -p "$OUT"
SRC="$OUT/serve-ab-src" BLD="$OUT/serve-ab-build"
git worktree remove --force "$SRC" 2>/dev/null || rm -rf "$SRC"
git worktree add --detach "$SRC" "$REV" >/dev/null 2>&1
cmake -S "$SRC" -B "$BLD" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BLD" --target speechface >/dev/null
cmake --build build --target speechface bench_serve >/dev/null
BASE=$(git rev-parse --short "$REV") HEAD_REV=$(git rev-parse --short HEAD)
[ -z "$(git status --porcelain --untracked-files=no)" ] || HEAD_REV="$HEAD_REV+changes"
TABLE="$OUT/serve-ab.md"
{
  echo "| rev | rep | streams | frames | frames dropped | audio blocks dropped | server p50 / p99 (ms) | round trip p50 / p99 (ms) | server CPU (cores) | client CPU (cores) | server RSS (MB) |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|"
} > "$TABLE"
for rep in $(seq "$REPS"); do
  for side in base head; do
    if [ "$side" = base ]; then CLI="$BLD/cli/speechface" LABEL="$BASE"; else CLI=./build/cli/speechface LABEL="$HEAD_REV"; fi
    [ -x "$CLI" ] || CLI="$BLD/engine/cli/speechface"  # before the CLI moved to the top level
    ./build/bench/bench_serve --cli "$CLI" --streams "$STREAMS" --seconds "$SECONDS_EACH" 2>/dev/null |
      grep -E '^\| [0-9]' | sed "s/^| /| $LABEL | $rep | /" >> "$TABLE"
  done
done
git worktree remove --force "$SRC" >/dev/null 2>&1 || true  # after the runs: its CLI serves its web/
cat "$TABLE"
