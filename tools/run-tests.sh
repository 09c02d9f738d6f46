#!/usr/bin/env bash
# Set-up, build and the whole test suite, on a fresh Debian 12 machine as root:
#  1. the Release build;
#  2. a fuzzing campaign of FUZZ_SECONDS (default 30) per harness (clang, libFuzzer, ASan + UBSan);
#  3. the test suite (the fuzz harnesses replay their seeds and regressions in it);
#  4. the suite again under AddressSanitizer and UndefinedBehaviorSanitizer (the asan preset,
#     build-asan/): every unit, functional and system test but the three longest (the
#     inversion presets, the fault injection and the 120-day Euler series, about 50 s in
#     Release and beyond 20 minutes under ASan), which run in the Release pass.
# Usage: bash tools/run-tests.sh   (BUILD_DIR=…; FUZZ_SECONDS=0 skips the campaign; FGMCAL_ASAN=0 the ASan pass)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DFGMCAL_WERROR="$werror"
cmake --build "$build" -j2
if [ "${FUZZ_SECONDS:-30}" != 0 ]; then
  echo "== fuzzing: ${FUZZ_SECONDS:-30} s per harness"
  MAIN_BUILD="$build" bash tools/fuzz/run.sh "${FUZZ_SECONDS:-30}"
fi
if [ "${FGMCAL_ASAN:-1}" = 1 ]; then
  echo "== the test suite under ASan + UBSan (build-asan/)"
  cmake --preset asan -DFGMCAL_WERROR="$werror" >/dev/null
  cmake --build --preset asan
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --preset asan -j2 --timeout 1200 -E '^(InvertPresets\.|FaultInjection\.|EulerOnSimulation\.LocalTimePrecessionShowsInTheSeries$)'
fi
echo "== the test suite (Release, $build/)"
ctest --test-dir "$build" --output-on-failure -j2
