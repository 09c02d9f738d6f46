#!/usr/bin/env bash
# Set-up, build and the main job on its embedded default, on a fresh Debian 12
# machine as root: simulate ten days of MSS-1A telemetry (with injected link
# faults) and its index files, run the four pipeline services as separate
# processes over real sockets, replay the period through them, wait until the
# last day's product is written, print the summary, stop the services, and
# measure the results against the simulation's truth (fgmcal verdict).
# Outputs: <build>/demo/ (simulation) and <build>/demo/work/ (database,
# archive, products, logs).
# Usage: bash tools/run-main.sh   (BUILD_DIR=…, DAYS=… to change the defaults)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
days="${DAYS:-10}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j2 --target fgmcal
fgmcal="$build/bin/fgmcal"
demo="$build/demo"
rm -rf "$demo"
"$fgmcal" simulate --start 2023-11-20 --days "$days" --out "$demo"
echo; echo "== the pipeline: ingest, scalar calibration, Euler angles, products"
"$fgmcal" pipeline --telemetry "$demo/telemetry" --indices "$demo/indices" --preflight "$demo/preflight.json" \
  --workdir "$demo/work" --timeout 1800
echo; echo "== operators' view of the database"
"$fgmcal" trend --db "$demo/work/fgmcal.db" --param S1
"$fgmcal" trend --db "$demo/work/fgmcal.db" --param alpha
"$fgmcal" history --db "$demo/work/fgmcal.db" ingest
echo; echo "== the run against the simulation's truth"
"$fgmcal" verdict --db "$demo/work/fgmcal.db" --truth "$demo/truth.json"
