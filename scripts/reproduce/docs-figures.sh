#!/usr/bin/env bash
# The pictures in README.md / docs/: the demo's lips and avatar controls (built-in model, built-in
# espeak-ng voice, through the live pipeline in real time).
set -euo pipefail
cd "$(dirname "$0")/../.."
bash scripts/ci/setup.sh
mkdir -p docs out
./build/cli/speechface demo --out out/demo-frames.csv --svg docs/demo-lips.svg --controls-svg docs/demo-controls.svg
