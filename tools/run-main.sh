#!/usr/bin/env bash
# Set-up, build and the main job on its embedded default, on a fresh Debian 12
# machine as root: simulate ten days of MSS-1A telemetry (with injected link
# faults) and its index files, run the four pipeline services as separate
# processes over real sockets, replay the period through them, wait until the
# last day's product is written, take a screenshot of the dashboard
# (fgmcal-web, in headless Chromium), print the summary, stop the services,
# write the calibration report (fgmcal report), and measure the results against the
# simulation's truth (fgmcal verdict).
# Outputs: <build>/demo/ (simulation, report/, dashboard.png) and
# <build>/demo/work/ (database, archive, products, logs).
# Usage: bash tools/run-main.sh   (BUILD_DIR=…, DAYS=… to change the defaults)
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/setup-debian.sh
build="${BUILD_DIR:-build}"
days="${DAYS:-10}"
# The build's own lines (CMake's package search, the compiler's progress) go to a log, shown on failure.
mkdir -p "$build"
echo "== build ($build/, log: $build/main-build.log)"
if ! { cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release && cmake --build "$build" -j2 --target fgmcal; } >"$build/main-build.log" 2>&1; then
  tail -n 40 "$build/main-build.log" >&2
  echo "run-main: the build failed (the whole log: $build/main-build.log)" >&2
  exit 1
fi
fgmcal="$build/bin/fgmcal"
demo="$build/demo"
rm -rf "$demo"
echo; echo "== the simulation: $days days of MSS-1A telemetry and indices"
"$fgmcal" simulate --quiet --start 2023-11-20 --days "$days" --out "$demo"
echo; echo "== the pipeline: ingest, scalar calibration, Euler angles, products"
# The services and the dashboard stay up 15 s after the run (--hold) for the dashboard's
# screenshot, taken in headless Chromium while they run.
out="$demo/pipeline.out"
"$fgmcal" pipeline --telemetry "$demo/telemetry" --indices "$demo/indices" --preflight "$demo/preflight.json" \
  --workdir "$demo/work" --timeout 1800 --hold 15 >"$out" &
pipeline=$!
while kill -0 "$pipeline" 2>/dev/null && ! grep -q "kept running" "$out"; do sleep 0.2; done
url=$(grep -o 'dashboard: http://[0-9.]*:[0-9]*/' "$out" | head -1 | cut -d' ' -f2 || true)
# The whole page: its height once filled (the page notes it in data-page-height), then the shot.
chrome=(chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --no-first-run --user-data-dir="$demo/chromium"
        --virtual-time-budget=15000)
height=1500
if [ -n "$url" ] && grep -q "kept running" "$out"; then
  h=$("${chrome[@]}" --window-size=1400,1500 --dump-dom "$url" 2>/dev/null | grep -o 'data-page-height="[0-9]*"' | grep -o '[0-9]*' || true)
  [ -n "$h" ] && [ "$h" -gt 0 ] && height=$((h + 20))
fi
if [ -n "$url" ] && grep -q "kept running" "$out" && "${chrome[@]}" --window-size=1400,"$height" \
    --screenshot="$demo/dashboard.png" "$url" >/dev/null 2>&1; then
  shot="dashboard screenshot: $demo/dashboard.png"
else
  shot="dashboard screenshot: not taken (see $demo/work/logs/web.log)"
fi
rm -rf "$demo/chromium"
status=0
wait "$pipeline" || status=$?
cat "$out"
echo "$shot"
[ "$status" -eq 0 ] || exit "$status"
echo; echo "== operators' view of the database"
"$fgmcal" trend --db "$demo/work/fgmcal.db" --param S1
"$fgmcal" trend --db "$demo/work/fgmcal.db" --param alpha
"$fgmcal" history --db "$demo/work/fgmcal.db" ingest
echo; echo "== the calibration report"
"$fgmcal" report --db "$demo/work/fgmcal.db" --out "$demo/report"
echo; echo "== the run against the simulation's truth"
"$fgmcal" verdict --db "$demo/work/fgmcal.db" --truth "$demo/truth.json" --report "$demo/report/report.html" \
  --dashboard "$demo/dashboard.png"
