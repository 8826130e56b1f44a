#!/usr/bin/env bash
# Set up, build and run the whole test suite: once as a normal optimised build, once under
# AddressSanitizer + UndefinedBehaviorSanitizer; warnings are errors in both (-DDEAP_WERROR=ON).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh"
BUILD_DIR=$root/build bash "$root/tools/build.sh" -DDEAP_WERROR=ON
(cd "$root/build" && ctest --output-on-failure -j2)
BUILD_DIR=$root/build-asan BUILD_TYPE=Debug bash "$root/tools/build.sh" -DDEAP_SANITIZE=ON \
  -DDEAP_WERROR=ON
(cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
   DEAP_SANITIZED=1 ctest --output-on-failure -j2)
