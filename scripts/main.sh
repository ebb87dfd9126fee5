#!/usr/bin/env bash
# The main job on a built-in default: set up, then `speechface demo`: the built-in model and
# built-in speech (espeak-ng) through the live pipeline in real time. Frames go to
# out/demo-frames.csv, the lip plot to out/demo-lips.svg, the latency budget and summary to stderr.
# SPEECHFACE_MAIN=eval instead trains a speaker model on STEM-E2VA and prints Table 2 for its dev set.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/ci/setup.sh
mkdir -p out
if [ "${SPEECHFACE_MAIN:-demo}" = eval ]; then
  DATA="${SPEECHFACE_DATA:-../shared/data}"
  SPK="${SPK:-CXY}"
  ./build/cli/speechface train --manifest "$DATA/stem-e2va/$SPK-train.tsv" --out "out/$SPK.sfm"
  ./build/cli/speechface eval --model "out/$SPK.sfm" --manifest "$DATA/stem-e2va/$SPK-dev.tsv"
else
  ./build/cli/speechface demo --out out/demo-frames.csv --svg out/demo-lips.svg --controls-svg out/demo-controls.svg
  echo "main: frames in out/demo-frames.csv, plots in out/demo-lips.svg and out/demo-controls.svg" >&2
fi
