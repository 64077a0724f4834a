#!/usr/bin/env bash
# Quick start 2: install what is missing (including the test tools), build, run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --with-test-tools
scripts/build.sh
cd build
ctest --output-on-failure -j 2 --timeout 900 "$@"
