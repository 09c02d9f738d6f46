#!/usr/bin/env bash
# Throughput of the whole pipeline: DAYS (default 30) simulated days at 1 Hz
# replayed with --max through the four services; prints the wall time (the
# simulation itself excluded) and each service's peak resident memory.
# Usage: tools/bench/bench-pipeline.sh [BUILD_DIR] [DAYS]
set -euo pipefail
build=${1:-build}
days=${2:-30}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$build/bin/fgmcal" simulate --start 2023-11-20 --days "$days" --out "$work/sim" --scenario <(echo '{"swarm": {"enabled": false}}') >/dev/null
start=$(date +%s.%N)
"$build/bin/fgmcal" pipeline --telemetry "$work/sim/telemetry" --indices "$work/sim/indices" \
  --preflight "$work/sim/preflight.json" --workdir "$work/run" --timeout 3600 | grep -E '^(pipeline|peak)'
end=$(date +%s.%N)
echo "pipeline throughput: $days days at 1 Hz in $(awk "BEGIN { printf \"%.1f\", $end - $start }") s wall (target: 30 days in 60 s)"
