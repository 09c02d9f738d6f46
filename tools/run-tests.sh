#!/usr/bin/env bash
# Set-up, build and the whole test suite, on a fresh Debian 12 machine as root. Stages:
#  1. setup: the Debian packages (deploy/setup-debian.sh);
#  2. build: the Release build (build/), warnings as errors in CI;
#  3. release tests: every test of the suite (the fuzz harnesses replay their seeds and
#     regressions in it), the `long` ones first;
#  4. fuzz: a campaign of FUZZ_SECONDS (default 30) per harness, one harness per core
#     (clang, libFuzzer, ASan + UBSan, build-fuzz/);
#  5. sanitizer tests: the suite again under AddressSanitizer and UndefinedBehaviorSanitizer
#     (the asan preset, build-asan/), every unit, functional and system test but those
#     labelled `long` (ctest -LE long: the many-seed statistics, the month-long
#     simulations, the long system tests; tests/CMakeLists.txt names them), which run in
#     stage 3 only.
# At the end (also when a stage fails) it prints each stage's wall time and the total.
# Usage: bash tools/run-tests.sh   (BUILD_DIR=…; FUZZ_SECONDS=0 skips the campaign; FGMCAL_ASAN=0 the
#   sanitizer pass; FGMCAL_CLEAN_BUILDS=1, the default in CI, removes build-fuzz/ and build-asan/ once
#   their stage has passed, so that the run needs room for two build folders at a time, not three)
set -euo pipefail
cd "$(dirname "$0")/.."

stages=()
run_start=$(date +%s)
stage_start=$run_start
stage_name=""
stage() {  # stage NAME: ends the running stage (its time kept) and starts NAME
  local now
  now=$(date +%s)
  [ -n "$stage_name" ] && stages+=("$(printf '%-18s %5d s' "$stage_name" $((now - stage_start)))")
  stage_name="$1"
  stage_start=$now
  [ -n "$1" ] && echo "== $1 ($(df -h --output=avail . | tail -1 | tr -d ' ') free on disk)"
  return 0
}
summary() {
  local rc=$? now
  now=$(date +%s)
  [ -n "$stage_name" ] && stages+=("$(printf '%-18s %5d s%s' "$stage_name" $((now - stage_start)) "$([ "$rc" -ne 0 ] && echo '  (failed)')")")
  echo "== stage times"
  printf '%s\n' "${stages[@]}"
  printf '%-18s %5d s (%d min %02d s)\n' total $((now - run_start)) $(((now - run_start) / 60)) $(((now - run_start) % 60))
  exit "$rc"
}
trap summary EXIT

build="${BUILD_DIR:-build}"
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
clean="${FGMCAL_CLEAN_BUILDS:-0}"
[ "${CI:-}" = "true" ] && clean="${FGMCAL_CLEAN_BUILDS:-1}"

stage setup
bash deploy/setup-debian.sh

stage build
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DFGMCAL_WERROR="$werror" >/dev/null
cmake --build "$build" -j2

stage "release tests"
ctest --test-dir "$build" --output-on-failure -j2

if [ "${FUZZ_SECONDS:-30}" != 0 ]; then
  stage fuzz
  echo "${FUZZ_SECONDS:-30} s per harness"
  MAIN_BUILD="$build" bash tools/fuzz/run.sh "${FUZZ_SECONDS:-30}"
  echo "$(du -sh "${FUZZ_BUILD:-build-fuzz}" | cut -f1) in ${FUZZ_BUILD:-build-fuzz}/"
  if [ "$clean" = 1 ]; then rm -rf "${FUZZ_BUILD:-build-fuzz}"; fi
fi

if [ "${FGMCAL_ASAN:-1}" = 1 ]; then
  stage "sanitizer build"
  cmake --preset asan -DFGMCAL_WERROR="$werror" >/dev/null
  cmake --build --preset asan
  stage "sanitizer tests"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --preset asan -j2 --timeout 1200 -LE long
  echo "$(du -sh build-asan | cut -f1) in build-asan/"
  if [ "$clean" = 1 ]; then rm -rf build-asan; fi
fi
stage ""
