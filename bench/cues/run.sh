#!/usr/bin/env bash
# speechface's cues beside Rhubarb Lip Sync's (its WebAssembly build from npm, pinned in
# bench/cues/package-lock.json), scored against the English fixtures' phone labels: bench/cues/score.py.
#   bash bench/cues/run.sh [--fps 24]
set -euo pipefail
cd "$(dirname "$0")"
[ -d node_modules/rhubarb-lip-sync-wasm ] || npm ci --ignore-scripts --no-audit --no-fund --loglevel=error >&2
exec /usr/bin/python3 score.py ../../build/cli/speechface ../../../shared/data "$@"
