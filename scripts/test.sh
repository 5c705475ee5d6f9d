#!/usr/bin/env bash
# Sets everything up, builds Release (library, CLI, tests, benchmarks) and runs the whole test suite.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/setup.sh"
bash "$root/scripts/build.sh"
build="${HEMO_BUILD_DIR:-$root/build}"
cd "$build"
ctest --output-on-failure --parallel 2 --timeout 900
