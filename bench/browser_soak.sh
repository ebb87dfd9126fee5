#!/usr/bin/env bash
# The in-page engine for 30 minutes (SECONDS to change it) in headless Chromium: tests/wasm/test_soak.py
# at full length (the test suite runs it for 3 minutes), its figures to bench/out/browser-soak.txt;
# bench/RESULTS.md section 12 and docs/BROWSER.md quote them. Run after scripts/build-wasm.sh.
#   bash bench/browser_soak.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p bench/out
{ echo "date=$(date -u +%FT%TZ) rev=$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!bench' || echo +changes) cpu=\"$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | xargs)\" nproc=$(nproc)"
  /usr/bin/python3 tests/wasm/test_soak.py . "${1:-1800}" 2>&1; } | tee bench/out/browser-soak.txt
