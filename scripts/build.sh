#!/usr/bin/env bash
# Configures and builds Hemo in Release into build/ (or $HEMO_BUILD_DIR). Extra arguments are
# passed to `cmake --build` (e.g. --target hemo_cli).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${HEMO_BUILD_DIR:-$root/build}"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" --parallel "$(nproc)" "$@"
