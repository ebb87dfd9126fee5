#!/usr/bin/env bash
# The main job on a built-in default: set up, train a speaker model on STEM-E2VA and print the
# paper's Table 2 for its dev set (text-free, triangular smoothing).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
DATA="${SPEECHFACE_DATA:-../shared/data}"
SPK="${SPK:-CXY}"
mkdir -p out
./build/engine/cli/speechface train --manifest "$DATA/stem-e2va/$SPK-train.tsv" --out "out/$SPK.sfm"
./build/engine/cli/speechface eval --model "out/$SPK.sfm" --manifest "$DATA/stem-e2va/$SPK-dev.tsv"
