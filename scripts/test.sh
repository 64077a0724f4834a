#!/usr/bin/env bash
# Quick start 2: install what is missing (including the test tools), build, run every test.
# When tests fail, their failure lines and last lines are printed once more at the very end, so a
# log cut in the middle still shows why.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --with-test-tools
scripts/build.sh
cd build
rc=0
ctest --output-on-failure -j 2 --timeout 900 --output-junit ctest-results.xml "$@" || rc=$?
if [ "$rc" -ne 0 ] && [ -f ctest-results.xml ]; then
  /usr/bin/python3 ../scripts/failure_summary.py ctest-results.xml || true
fi
exit "$rc"
