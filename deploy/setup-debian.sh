#!/usr/bin/env bash
# Installs the Debian 12 packages fgmcal needs to build, test and run.
# Idempotent: packages already present are left alone; apt-get update runs
# once, and only when something is missing. Run as root.
set -euo pipefail

packages=(
  cmake g++ make pkg-config python3
  libeigen3-dev libceres-dev
  libzmq3-dev cppzmq-dev
  libssl-dev   # SHA-256 of the products
  nlohmann-json3-dev
  libsqlite3-dev sqlite3 libsqlitecpp-dev
  libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  liberfa-dev
  libcli11-dev
  libgeographiclib-dev   # benchmark peer only
  clang libclang-rt-14-dev   # the fuzz harnesses (libFuzzer, sanitizers)
  libjcdf-java default-jre-headless   # the users' CDF reader, in the product tests
  gnuplot-nox fonts-dejavu-core   # the report's figures (cairo terminals)
  libcpp-httplib-dev libjs-dygraphs   # the dashboard (fgmcal-web) and its charts
  chromium   # the dashboard's browser test and the main job's screenshot (headless)
  iproute2   # ip netns: the other hosts of the authenticated-bus test (test_curve_netns)
  bsdutils   # script: the terminal of the progress-bar test (essential in Debian; named for minimal images)
  python3-numpy python3-erfa   # ../shared/tools/icd_sim.py, the independent simulator of test_icd_sim
  prometheus   # promtool: /metrics and deploy/prometheus/'s alerting rules checked in the tests (Debian ships it with the server)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing packages (${missing[*]}); run as root to install them" >&2
    exit 1
  fi
  echo "setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
  # apt's and dpkg's lines (a thousand and more on a fresh machine) go to a log, shown on failure.
  log=/var/log/fgmcal-setup-apt.log
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"; } \
      >"$log" 2>&1; then
    tail -n 40 "$log" >&2
    echo "setup: apt-get failed (the whole log: $log)" >&2
    exit 1
  fi
  echo "setup: installed $(grep -c '^Setting up ' "$log") packages with their dependencies (log: $log)"
  # The downloaded .deb files are not needed once installed (about 1.5 GB on a fresh machine):
  # the builds and the test suite need that room on a small disk.
  apt-get clean
else
  echo "setup: all Debian packages present"
fi
