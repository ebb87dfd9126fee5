#!/usr/bin/env bash
# The whole test suite. Set-up (packages + Release build), then:
#   1. ctest on the Release build: unit (SPTK references), live, queue stress, functional (real data,
#      command line, fault injection), the one-hour soak, JACK device tests
#   2. the same suite under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/; UB is fatal;
#      the soak shortened to 10 minutes of audio)
#   3. the live pipeline, pool and queue-stress tests under ThreadSanitizer (build-tsan/), and serve's
#      protocol test against a TSan server
#   4. a fuzz smoke: each libFuzzer target for FUZZ_SECONDS (default 15, fixed seed 1) on its seed corpus
#   5. Windows: the mingw-w64 cross build (scripts/build-windows.sh) and its tests under Wine (ctest in
#      build-windows/: the C API's frames against this Linux build, import tables, the installed package's
#      C example; tests/windows/README.md)
# After each stage: the count of tests run and skipped (scripts/ci/skips.py); with CI=true a skip that
# tests/allowed-skips.txt does not list (by design: the allocation counts under sanitizers) fails.
# SPEECHFACE_QUICK=1 runs stage 1 only. On 2 cores the whole run takes about 20 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
T0=$SECONDS
bash scripts/ci/setup.sh
took() { echo "test: $1 took $((SECONDS - T0)) s" >&2; T0=$SECONDS; }
took "set-up (packages, Release build)"
echo "test: 1/5 Release suite" >&2
(cd build && ctest -j2 --output-on-failure --timeout 900 --output-junit junit.xml)
/usr/bin/python3 scripts/ci/skips.py release build/junit.xml
took "stage 1/5"
[ "${SPEECHFACE_QUICK:-0}" = 1 ] && exit 0

echo "test: 2/5 AddressSanitizer + UBSan suite" >&2
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSPEECHFACE_ASAN=ON -DSPEECHFACE_BENCH=OFF >/dev/null
cmake --build build-asan
# ALSA's external plugins (alsa-plugins, installed for the Windows capture test) leak inside
# themselves when PortAudio probes their PCMs (pulse, jack) and are then dlclosed, so LSan cannot name
# them for tests/lsan.supp: this stage keeps ALSA from loading them (ALSA_PLUGIN_DIR).
(cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 LSAN_OPTIONS=suppressions="$PWD/../tests/lsan.supp" \
  ALSA_PLUGIN_DIR=/nonexistent UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 SPEECHFACE_SOAK_S=600 ctest -j2 --output-on-failure --timeout 1800 --output-junit junit.xml)
/usr/bin/python3 scripts/ci/skips.py asan build-asan/junit.xml
took "stage 2/5 (incl. build)"

echo "test: 3/5 ThreadSanitizer: streams, session, C API, queues" >&2
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSPEECHFACE_TSAN=ON -DSPEECHFACE_BENCH=OFF >/dev/null
cmake --build build-tsan --target live_tests queue_tests speechface
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/tsan.supp"
SPEECHFACE_SOAK_S=30 ./build-tsan/tests/live_tests --gtest_output=xml:build-tsan/live_tests.xml
./build-tsan/tests/queue_tests --gtest_output=xml:build-tsan/queue_tests.xml
# serve's loops, builder thread and shared counters: the protocol test against the TSan server (a race
# halts it, and the test fails).
/usr/bin/python3 tests/serve/test_serve.py build-tsan/cli/speechface "$(realpath ../shared/data)"
/usr/bin/python3 scripts/ci/skips.py tsan build-tsan/live_tests.xml build-tsan/queue_tests.xml
took "stage 3/5 (incl. build)"

echo "test: 4/5 fuzz smoke" >&2
FUZZ_SEED="${FUZZ_SEED:-1}" FUZZ_SECONDS="${FUZZ_SECONDS:-15}" FUZZ_RUNS=100000000 bash scripts/ci/fuzz.sh
took "stage 4/5 (incl. build)"

echo "test: 5/5 Windows: mingw-w64 cross build, its tests under Wine" >&2
bash scripts/build-windows.sh
(cd build-windows && ctest -j2 --output-on-failure --timeout 900 --output-junit junit.xml)
/usr/bin/python3 scripts/ci/skips.py windows build-windows/junit.xml
took "stage 5/5 (incl. build)"
