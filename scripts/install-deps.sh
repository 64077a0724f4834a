#!/usr/bin/env bash
# Installs what the build and the tests need on Debian 12, only what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config git
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools default-jre-headless
  libeigen3-dev libspdlog-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libzstd-dev liblz4-dev zlib1g-dev
  libfuzzylite-dev fuzzylite gnuplot-nox
  python3 python3-scipy python3-numpy
  clang libclang-rt-14-dev
  cyclonedds-dev cyclonedds-tools
  iproute2 openssl procps
  libboost-dev libssl-dev
)
# The console's browser tests drive Debian's Chromium (no browser download).
# and hygiene.format checks the C++ formatting with Debian 12's clang-format.
[ "${1:-}" = "--with-test-tools" ] && packages+=(chromium clang-format-14 gdb)
command -v node > /dev/null 2>&1 || packages+=(nodejs)
command -v npm > /dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2> /dev/null | grep -q "install ok installed" || missing+=("$p")
done
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
else
  echo "all Debian packages present"
fi

# The console page's plotting library (locked version), served from the checkout: never fetched
# by the browser at run time.
if [ ! -f services/console/web/node_modules/uplot/dist/uPlot.iife.min.js ]; then
  npm ci --prefix services/console/web --no-audit --no-fund
fi
# The independent MCAP reader, and the console tests' browser driver and Foxglove client (locked
# versions).
if [ "${1:-}" = "--with-test-tools" ]; then
  if [ ! -d tests/unit/mcap/js/node_modules ]; then
    npm ci --prefix tests/unit/mcap/js --no-audit --no-fund
  fi
  if [ ! -d tests/console/node_modules ]; then
    npm ci --prefix tests/console --no-audit --no-fund
  fi
fi
