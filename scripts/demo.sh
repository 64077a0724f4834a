#!/usr/bin/env bash
# Quick start 1: install what is missing, build, and run the main job — a simulated session of the
# whole system (seven services and the plant simulator as separate processes over DDS).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
exec build/bin/rehab launch deploy/single_host.json "$@"
