#!/usr/bin/env bash
# The whole test suite: set-up (packages + build), then ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cd build
ctest -j2 --output-on-failure --timeout 900
