#!/usr/bin/env bash
# Set-up, build and the whole test suite, on a fresh Debian 12 machine as root.
# Usage: bash tools/run-tests.sh   (BUILD_DIR=… to choose the build folder)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DFGMCAL_WERROR="$werror"
cmake --build "$build" -j2
ctest --test-dir "$build" --output-on-failure -j2
