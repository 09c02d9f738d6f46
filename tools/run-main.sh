#!/usr/bin/env bash
# Set-up, build and the main job on its embedded default, on a fresh Debian 12
# machine as root: simulate two days of MSS-1A telemetry (with injected link
# faults) and its indices, inspect the stream, calibrate the FGM against the
# CDSM day by day, and estimate the Euler angles against CHAOS-7 on the night
# side with the Dst-driven external field. Outputs go to <build>/demo/.
# Usage: bash tools/run-main.sh   (BUILD_DIR=… to choose the build folder)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j2 --target fgmcal
fgmcal="$build/bin/fgmcal"
demo="$build/demo"
rm -rf "$demo"
"$fgmcal" simulate --start 2023-11-20 --days 2 --out "$demo"
echo; echo "== telemetry as received (faults injected by the simulator are listed in $demo/truth.json)"
"$fgmcal" inspect "$demo/telemetry"
echo; echo "== daily scalar calibration"
"$fgmcal" calibrate-scalar --telemetry "$demo/telemetry" --preflight "$demo/preflight.json" --json > "$demo/scalar.json"
"$fgmcal" calibrate-scalar --telemetry "$demo/telemetry" --preflight "$demo/preflight.json"
echo; echo "== Euler angles (night side, Dst-driven external field); truth: 89.93 55.33 0.41 deg"
"$fgmcal" estimate-euler --telemetry "$demo/telemetry" --preflight "$demo/preflight.json" --indices "$demo/indices" \
  --scalar "$demo/scalar.json" --select night --external dst
echo; echo "written: $demo/ (telemetry, indices, swarm, preflight.json, truth.json, scalar.json)"
