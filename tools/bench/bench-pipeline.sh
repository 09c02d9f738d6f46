#!/usr/bin/env bash
# Throughput of the whole pipeline: DAYS (default 30) simulated days at RATE Hz
# (FGM rate, default 1; ICD §3 allows up to 50) replayed through the four
# services; prints the wall time (the simulation itself excluded) and each
# service's peak resident memory.
# Usage: tools/bench/bench-pipeline.sh [BUILD_DIR] [DAYS] [RATE] [MODEL]
#   tools/bench/bench-pipeline.sh build 201     # the source paper's period at 1 Hz, the shipped configuration (model spline)
#   tools/bench/bench-pipeline.sh build 1 50    # one day at 50 Hz
#   tools/bench/bench-pipeline.sh build 201 1 daily   # calibration.model = daily (daily fits and segments applied)
set -euo pipefail
build=${1:-build}
days=${2:-30}
rate=${3:-1}
here=$(cd "$(dirname "$0")/../.." && pwd)
# The model: the shipped configuration's unless given.
model=${4:-$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["calibration"]["model"])' "$here/config/mss1a.json")}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$build/bin/fgmcal" simulate --start 2023-11-20 --days "$days" --rate "$rate" --quiet --out "$work/sim" --scenario <(echo '{"swarm": {"enabled": false}}') >/dev/null
python3 -c 'import json, sys; c = json.load(open(sys.argv[1])); c["calibration"]["model"] = sys.argv[2]; json.dump(c, open(sys.argv[3], "w"))' \
  "$here/config/mss1a.json" "$model" "$work/config.json"
sync  # the simulation's files on disk before the clock starts: its write-back is not the pipeline's work
start=$(date +%s.%N)
"$build/bin/fgmcal" pipeline --telemetry "$work/sim/telemetry" --indices "$work/sim/indices" \
  --preflight "$work/sim/preflight.json" --workdir "$work/run" --config "$work/config.json" --timeout 3600 | grep -E '^(pipeline|peak)'
end=$(date +%s.%N)
echo "pipeline throughput ($model): $days days at $rate Hz in $(awk "BEGIN { printf \"%.1f\", $end - $start }") s wall (targets: 201 days at 1 Hz in 120 s, one 50 Hz day in 60 s)"
