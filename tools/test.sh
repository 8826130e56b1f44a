#!/usr/bin/env bash
# Set up, build and run the whole test suite: once as a normal optimised build, once under
# AddressSanitizer + UndefinedBehaviorSanitizer, warnings as errors in both (-DDEAP_WERROR=ON),
# with the packaging tests of a shared build between them;
# then fuzz each parser briefly (tools/fuzz.sh).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh" --fuzz
BUILD_DIR=$root/build bash "$root/tools/build.sh" -DDEAP_WERROR=ON
(cd "$root/build" && ctest --output-on-failure -j2)
# the packaging contract of a shared libdeapfit (BUILD_SHARED_LIBS=ON) beside the static one: its
# exported symbols against the headers, and consumers built against its install; only those two
# tests, to keep CI time low (only what they need is built: the library, the command, its man page)
cmake -S "$root" -B "$root/build-shared" -DCMAKE_BUILD_TYPE=Release -DBUILD_SHARED_LIBS=ON \
  -DDEAP_WERROR=ON -DDEAP_BUILD_TOOLS=OFF >/dev/null
cmake --build "$root/build-shared" -j"$(nproc)" --target deapfit deapfit_cli deapfit_man
(cd "$root/build-shared" && ctest --output-on-failure -R '^(test_packaging|test_install)$')
BUILD_DIR=$root/build-asan BUILD_TYPE=Debug bash "$root/tools/build.sh" -DDEAP_SANITIZE=ON \
  -DDEAP_WERROR=ON
(cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
   DEAP_SANITIZED=1 ctest --output-on-failure -j2)
# a short libFuzzer run of every parser (tests/corpus as seeds; test_fuzz_replay above replays it)
FUZZ_DIR=$root/build-fuzz bash "$root/tools/fuzz.sh" "${DEAP_FUZZ_SECONDS:-20}"
