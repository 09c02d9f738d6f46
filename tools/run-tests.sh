#!/usr/bin/env bash
# Set-up, build and the whole test suite, on a fresh Debian 12 machine as root:
#  1. the Release build;
#  2. a fuzzing campaign of FUZZ_SECONDS (default 30) per harness (clang, libFuzzer, ASan + UBSan);
#  3. the test suite (the fuzz harnesses replay their seeds and regressions in it);
#  4. the suite again under AddressSanitizer and UndefinedBehaviorSanitizer (the asan preset,
#     build-asan/): every unit, functional and system test but the three longest (the
#     inversion presets, the fault injection and the 120-day Euler series, about 50 s in
#     Release and beyond 20 minutes under ASan), which run in the Release pass.
# Usage: bash tools/run-tests.sh   (BUILD_DIR=…; FUZZ_SECONDS=0 skips the campaign; FGMCAL_ASAN=0 the ASan pass;
#   FGMCAL_CLEAN_BUILDS=1, the default in CI, removes build-fuzz/ and build-asan/ once their stage has passed,
#   so that the run needs room for two build folders at a time, not three)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
clean="${FGMCAL_CLEAN_BUILDS:-0}"
[ "${CI:-}" = "true" ] && clean="${FGMCAL_CLEAN_BUILDS:-1}"
echo "== disk: $(df -h --output=avail . | tail -1 | tr -d ' ') free"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DFGMCAL_WERROR="$werror"
cmake --build "$build" -j2
if [ "${FUZZ_SECONDS:-30}" != 0 ]; then
  echo "== fuzzing: ${FUZZ_SECONDS:-30} s per harness"
  MAIN_BUILD="$build" bash tools/fuzz/run.sh "${FUZZ_SECONDS:-30}"
  echo "== disk: $(df -h --output=avail . | tail -1 | tr -d ' ') free after the campaign ($(du -sh "${FUZZ_BUILD:-build-fuzz}" | cut -f1) in ${FUZZ_BUILD:-build-fuzz}/)"
  if [ "$clean" = 1 ]; then rm -rf "${FUZZ_BUILD:-build-fuzz}"; fi
fi
if [ "${FGMCAL_ASAN:-1}" = 1 ]; then
  echo "== the test suite under ASan + UBSan (build-asan/)"
  cmake --preset asan -DFGMCAL_WERROR="$werror" >/dev/null
  cmake --build --preset asan
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --preset asan -j2 --timeout 1200 -E '^(InvertPresets\.|FaultInjection\.|EulerOnSimulation\.LocalTimePrecessionShowsInTheSeries$)'
  echo "== disk: $(df -h --output=avail . | tail -1 | tr -d ' ') free after the ASan pass ($(du -sh build-asan | cut -f1) in build-asan/)"
  if [ "$clean" = 1 ]; then rm -rf build-asan; fi
fi
echo "== the test suite (Release, $build/)"
ctest --test-dir "$build" --output-on-failure -j2
