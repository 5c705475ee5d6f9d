#!/usr/bin/env bash
# For developers (not part of CI, which runs scripts/test.sh): the same setup, then the library,
# CLI and tests built with AddressSanitizer and UndefinedBehaviorSanitizer into build-sanitized/
# (or $HEMO_SANITIZED_DIR), and the whole suite run there; any memory error or undefined behaviour
# stops its test with a report. On a 2-core machine: ~9 min to build, ~7.5 min to run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${HEMO_SANITIZED_DIR:-$root/build-sanitized}"
bash "$root/scripts/setup.sh"
flags="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHEMO_BUILD_BENCHMARKS=OFF \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
cmake --build "$build" --parallel "$(nproc)"
cd "$build"
ctest --output-on-failure --parallel 2 --timeout 1800
