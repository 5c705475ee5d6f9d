#!/usr/bin/env bash
# Sets everything up, builds Release and runs the main demo. Frames and pictures go to out/demo/
# (the demo's own folder, replaced on each run); extra arguments go to `hemo demo`.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/setup.sh"
bash "$root/scripts/build.sh" --target hemo_cli
build="${HEMO_BUILD_DIR:-$root/build}"
cd "$root"
"$build/hemo" demo --out out/demo --overwrite --images "$@"
