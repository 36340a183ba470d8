#!/usr/bin/env bash
# bootstrap.sh demo|test|bench [args...]
#
# Installs whatever is missing on a fresh Debian machine with Python 3.11 (the Debian libraries the
# wheels need, a virtualenv in .venv, the package with its test extras), then runs:
#   demo   the main job on the committed sample log (replay, save-maps, graph, report into out/campus)
#   test   the test suite (pytest; extra args go to pytest)
#   bench  the benchmarks (figures and ratios against baselines measured in the same run)
set -euo pipefail
cd "$(dirname "$0")"
MODE=${1:-demo}
shift || true

PY=${PYTHON:-python3}
SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"

apt_missing() {  # prints the Debian packages from "$@" that are not installed
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}

apt_install() {
  [ $# -gt 0 ] || return 0
  command -v apt-get >/dev/null || { echo "bootstrap: need Debian packages $* but apt-get is absent" >&2; exit 2; }
  echo "bootstrap: installing Debian packages: $*" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "$@" >/dev/null
}

# open3d's wheel links libusb-1.0 and libgomp; the test suite cross-checks ROS1 bags with ROS's own
# rosbag reader (Debian's python3-rosbag, run by Debian's /usr/bin/python3) and opens the HTML
# report in headless Chromium (Debian's chromium and chromium-driver, driven by Selenium).
SYSTEM_PKGS=(libusb-1.0-0 libgomp1)
[ "$MODE" = test ] && SYSTEM_PKGS+=(python3-rosbag chromium chromium-driver)
# shellcheck disable=SC2046
apt_install $(apt_missing "${SYSTEM_PKGS[@]}")

if [ ! -x .venv/bin/python ]; then
  if ! "$PY" -m venv .venv 2>/dev/null; then
    apt_install python3-venv
    rm -rf .venv
    "$PY" -m venv .venv
  fi
fi
STAMP=".venv/.installed-$(sha256sum pyproject.toml | cut -c1-16)"
if [ ! -f "$STAMP" ]; then
  echo "bootstrap: installing mapmgr and its dependencies into .venv" >&2
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  .venv/bin/python -m pip install -q -e '.[test]'
  rm -f .venv/.installed-*
  touch "$STAMP"
fi
export PATH="$PWD/.venv/bin:$PATH"
export MPLBACKEND=Agg

case "$MODE" in
  demo)
    # The main job: replay the committed campus log (the seed's Fig. 1 tour) through the Map
    # Manager, save every map as map_server .pgm/.yaml, and draw the topological graph.
    WS=${1:-out/campus}
    mapmgr info sample_logs/campus.mcap
    mapmgr replay sample_logs/campus.mcap -w "$WS" --force
    mapmgr save-maps "$WS" --force
    mapmgr graph "$WS" --plot "$WS/graph.png" --force
    mapmgr report "$WS" -o "$WS/report.html" --truth sample_logs/campus.truth.json --force
    echo "bootstrap: the report is $WS/report.html (open it in a browser)" >&2
    ;;
  test)
    # One pytest process per logical CPU, a whole test module on one process (module fixtures are
    # built once); MAPMGR_TEST_WORKERS=0 runs everything in this process.
    set +e
    python -m pytest -n "${MAPMGR_TEST_WORKERS:-logical}" --dist loadfile "$@"
    rc=$?
    set -e
    exit $rc
    ;;
  bench)
    for b in bench/bench_*.py; do
      echo "== $b"
      python "$b" "$@"
    done
    ;;
  *)
    echo "usage: bash bootstrap.sh demo|test|bench" >&2
    exit 2
    ;;
esac
