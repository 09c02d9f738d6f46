#!/usr/bin/env bash
# Starts the four services and the dashboard (fgmcal-web) locally with a
# configuration file, and stops them
# cleanly (SIGTERM: each finishes its unit of work, commits and exits 0).
# Usage: deploy/run-local.sh start CONFIG.json [BIN_DIR]
#        deploy/run-local.sh stop  CONFIG.json
# The services' process ids and logs are kept next to the configuration.
set -euo pipefail
cmd=${1:?start or stop}
config=$(realpath "${2:?configuration file}")
bin=${3:-$(dirname "$0")/../build/bin}
run=$(dirname "$config")/run
mkdir -p "$run"
case "$cmd" in
  start)
    for svc in ingest scalar euler products web; do
      if [ -f "$run/$svc.pid" ] && kill -0 "$(cat "$run/$svc.pid")" 2>/dev/null; then
        echo "fgmcal-$svc already running"; continue
      fi
      "$bin/fgmcal-$svc" --config "$config" >>"$run/$svc.log" 2>&1 &
      echo $! >"$run/$svc.pid"
      echo "started fgmcal-$svc (pid $!)"
    done
    ;;
  stop)
    for svc in web products euler scalar ingest; do
      [ -f "$run/$svc.pid" ] || continue
      pid=$(cat "$run/$svc.pid")
      if kill -TERM "$pid" 2>/dev/null; then
        for _ in $(seq 1 1200); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        echo "stopped fgmcal-$svc"
      fi
      rm -f "$run/$svc.pid"
    done
    ;;
  *) echo "usage: $0 start|stop CONFIG.json [BIN_DIR]" >&2; exit 2 ;;
esac
