#!/usr/bin/env bash
# Set-up, build and the main job on its embedded default, on a fresh Debian 12
# machine as root: CHAOS-7.18 (core + lithosphere to degree 60) along one day
# of an MSS-1-like orbit, written to <build>/orbit-field.csv with a summary.
# Usage: bash tools/run-main.sh   (BUILD_DIR=… to choose the build folder)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j2 --target fgmcal
"$build/bin/fgmcal" orbit-field --start 2023-11-20 --hours 24 --step-s 1 --out "$build/orbit-field.csv"
