#!/usr/bin/env bash
# A fuzzing campaign over every harness: SECONDS each (default 30), under
# AddressSanitizer and UndefinedBehaviorSanitizer, seeded from the test data.
# Usage: bash tools/fuzz/run.sh [SECONDS] [HARNESS …]   (FUZZ_BUILD=…, MAIN_BUILD=… to choose the build folders;
#   FUZZ_JOBS=N harnesses at a time, default one per core)
# Builds with clang into build-fuzz/; the corpus grows in build-fuzz/corpus/<harness>/.
# A crash is kept in tests/fuzz/regressions/<harness>/ (commit it: the test suite
# replays that folder) and the run fails. Prints executions per harness.
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds="${1:-30}"
shift || true
fuzz_build="${FUZZ_BUILD:-build-fuzz}"
main_build="${MAIN_BUILD:-build}"
all=(packet_reader shc cof kp dst omni2 preflight vires_csv config bus)
harnesses=("${@:-${all[@]}}")
[ "$#" -eq 0 ] && harnesses=("${all[@]}")

cmake -S . -B "$fuzz_build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DFGMCAL_FUZZ=ON -DFGMCAL_BUILD_TESTS=OFF -DFGMCAL_BUILD_BENCH=OFF >/dev/null
cmake --build "$fuzz_build" -j2 --target fuzz_all >/dev/null

# Seeds: the project's own files and a small simulated mission (the ICD formats as written).
shared=../shared/data
seeds="$fuzz_build/seeds"
rm -rf "$seeds"
mkdir -p "$seeds"
if [ -x "$main_build/bin/fgmcal" ]; then
  "$main_build/bin/fgmcal" simulate --start 2023-11-20 --days 1 --rate 0.02 --out "$seeds/sim" >/dev/null
fi
seed() {  # seed HARNESS FILE… (missing files are skipped)
  mkdir -p "$seeds/$1"
  local h="$1"
  shift
  for f in "$@"; do [ -f "$f" ] && head -c 65536 "$f" >"$seeds/$h/$(basename "$f")"; done
  return 0
}
seed packet_reader "$seeds"/sim/telemetry/*
seed shc config/models/IGRF13.shc config/models/CHAOS-7.18_core.shc "$shared"/models/SW_OPER_MCO_SHA_2D.shc
seed cof config/models/*.COF "$shared"/models/*.COF
seed kp "$shared"/indices/Kp_ap_Ap_SN_F107_2024-01.txt "$seeds"/sim/indices/Kp_ap_since_1932.txt
seed dst "$shared"/indices/SW_OPER_AUX_DST_2F_*.DBL "$seeds"/sim/indices/dst*.txt
seed omni2 "$shared"/indices/omni2_*.dat "$seeds"/sim/indices/omni2_*.dat
seed preflight "$seeds"/sim/preflight.json
seed vires_csv "$shared"/swarm/*_vires.csv "$seeds"/sim/swarm/*.csv
seed config config/mss1a.json
mkdir -p "$seeds/bus"
python3 - "$seeds/bus/day_complete" <<'PY'
import sys
frames = [b"day.complete", b"fgmcal-bus/1",
          b'{"producer":"ingest","sequence":1,"sample_time":0.0,"publish_utc":"2023-11-21T00:10:00.000Z"}',
          b'{"date":"2023-11-20"}']
open(sys.argv[1], "wb").write(b"".join(bytes([len(f)]) + f for f in frames))
PY

# Harnesses run FUZZ_JOBS at a time (default: one per core), each for SECONDS of its own.
jobs="${FUZZ_JOBS:-$(nproc)}"
fuzz_one() {  # fuzz_one HARNESS: runs it, writes "<executions> <rc>" to its .result file
  local h="$1" corpus="$fuzz_build/corpus/$1" crashes="tests/fuzz/regressions/$1" log="$fuzz_build/fuzz-$1.log" rc execs
  mkdir -p "$corpus" "$crashes"
  set +e
  # An input is at most 64 KiB; the readers' memory is bounded by 16x their input and 16 MiB, so
  # one allocation beyond 64 MiB is a finding (an input that asks for far more than it holds).
  "$fuzz_build/bin/fuzz-$h" -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -malloc_limit_mb=64 -timeout=10 \
    -print_final_stats=1 -artifact_prefix="$crashes/" "$corpus" "$seeds/$h" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo 0)
  echo "$execs $rc" >"$fuzz_build/fuzz-$h.result"
}
running=0
for h in "${harnesses[@]}"; do
  rm -f "$fuzz_build/fuzz-$h.result"
  fuzz_one "$h" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait

status=0
printf '%-14s %10s %12s %s\n' harness seconds executions result
for h in "${harnesses[@]}"; do
  read -r execs rc <"$fuzz_build/fuzz-$h.result" || { execs=0; rc=1; }
  if [ "$rc" -eq 0 ]; then result=ok; else result="FOUND (see $fuzz_build/fuzz-$h.log; input kept in tests/fuzz/regressions/$h/)"; status=1; fi
  printf '%-14s %10s %12s %s\n' "$h" "$seconds" "$execs" "$result"
done
exit "$status"
