#!/usr/bin/env bash
# Regenerates what the README shows of the main job from a run of it on the code as it is:
# the end of its output (from "== the run against the simulation's truth", between the
# README's main-job-output markers) and the images docs/images/dashboard.png (the
# dashboard's whole page, taken while the services run) and docs/images/report-fig1.png.
# Usage: bash tools/update-readme.sh   (runs tools/run-main.sh; BUILD_DIR as there)
set -euo pipefail
cd "$(dirname "$0")/.."
build="${BUILD_DIR:-build}"
out=$(mktemp)
trap 'rm -f "$out"' EXIT
bash tools/run-main.sh >"$out" 2>&1 || { tail -n 30 "$out" >&2; echo "update-readme: the main job failed" >&2; exit 1; }
cp "$build/demo/dashboard.png" docs/images/dashboard.png
cp "$build/demo/report/fig1_parameters.png" docs/images/report-fig1.png
python3 - "$out" <<'PY'
import re, sys
run = open(sys.argv[1], encoding="utf-8").read()
tail = run[run.index("== the run against the simulation's truth"):].rstrip("\n")
if re.search(r"(^|\s)/(work|home|root|tmp)/", tail):
    sys.exit("update-readme: the output names a machine's absolute path:\n" + tail)
readme = open("README.md", encoding="utf-8").read()
begin, end = "<!-- main-job-output:begin -->\n```\n", "\n```\n<!-- main-job-output:end -->"
a, b = readme.index(begin) + len(begin), readme.index(end)
open("README.md", "w", encoding="utf-8").write(readme[:a] + tail + readme[b:])
print("README.md: the main job's output and docs/images/ updated")
PY
