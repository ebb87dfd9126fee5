#!/usr/bin/env bash
# The test suite as a slower machine runs it: `.ci/run` whole, with every browser test's Chromium,
# chromedriver, web server and speechface processes on CPU 0 only (tests/chromium.py pins the test's
# process to SPEECHFACE_PIN_CPUS at import; its children inherit it), which halves this 2-core machine
# for them; the rest runs under ctest -j2 as CI does. SLOW_CHECK_QUICK=1: the Release stage only.
# docs/TESTS.md ("Timing") lists the tests that time things and how each copes.
set -euo pipefail
cd "$(dirname "$0")/../.."
export SPEECHFACE_PIN_CPUS="${SPEECHFACE_PIN_CPUS:-0}"
[ "${SLOW_CHECK_QUICK:-0}" = 1 ] && export SPEECHFACE_QUICK=1
echo "slow-check: browser tests pinned to CPU(s) $SPEECHFACE_PIN_CPUS" >&2
exec bash .ci/run
