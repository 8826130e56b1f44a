#!/usr/bin/env bash
# Fuzzes every parser with libFuzzer + ASan + UBSan: builds tools/fuzz_{record,params,scene}.c
# with clang -fsanitize=fuzzer,address,undefined and runs each for SECONDS (default 60), seeded
# with tests/corpus (every file, all three targets) and the repository's own JSON files.
#
#   tools/fuzz.sh [SECONDS]            all targets, one after the other
#   FUZZ_TARGETS="params scene" tools/fuzz.sh 600
#   FUZZ_DIR=/tmp/x tools/fuzz.sh      where binaries, grown corpora and crashes go
#                                      (default /tmp/deapfit-fuzz)
#
# Needs clang with libFuzzer (Debian: clang; `tools/setup.sh --fuzz` installs it). Exit status 0
# when no target found anything; 1 with the crashing inputs listed (FUZZ_DIR/TARGET/crash-*,
# leak-*, timeout-*, oom-*). Turn a finding into tests/corpus/fuzz/NAME and fix it: the CTest
# test_fuzz_replay then replays it through all three targets in every build.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
secs=${1:-60}
out=${FUZZ_DIR:-/tmp/deapfit-fuzz}
targets=${FUZZ_TARGETS:-record params scene}
cc=${CC:-clang}
command -v "$cc" >/dev/null || { echo "fuzz.sh: $cc not found (tools/setup.sh --fuzz installs clang)" >&2; exit 2; }

flags=(-g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -DDEAP_LIBFUZZER -DDEAP_VERSION='"fuzz"' -I"$root/include" -I"$root/src")
declare -A sources libs
sources[record]="tools/fuzz_record.c src/record.c src/units.c src/error.c src/model.c"
libs[record]="-lcsv -lcrypto -lgsl -lgslcblas -lm"
sources[params]="tools/fuzz_params.c src/params.c src/io.c src/units.c src/error.c src/model.c"
libs[params]="-ljansson -lcrypto -lgsl -lgslcblas -lm"
sources[scene]="tools/fuzz_scene.c src/scene.c src/error.c src/model.c"
libs[scene]="-ljansson -lgsl -lgslcblas -lm"

status=0
for t in $targets; do
  dir="$out/$t"
  mkdir -p "$dir/corpus" "$dir/seeds"
  srcs=()
  for s in ${sources[$t]}; do srcs+=("$root/$s"); done
  # shellcheck disable=SC2086
  "$cc" "${flags[@]}" "${srcs[@]}" ${libs[$t]} -o "$dir/fuzz_$t"
  # seeds: the whole corpus (libFuzzer reads it recursively) for every target, plus the JSON
  # files a real user has
  if [[ $t == params ]]; then cp "$root"/fits/*.json "$root"/datasets/*/*.json "$dir/seeds/" 2>/dev/null || true; fi
  if [[ $t == scene ]]; then cp "$root"/datasets/scenes/*.json "$dir/seeds/"; fi
  echo "fuzz.sh: $t for ${secs} s (corpus $dir/corpus)" >&2
  set +e
  (cd "$dir" && nice "./fuzz_$t" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 \
     -print_final_stats=1 -artifact_prefix="$dir/" corpus seeds "$root/tests/corpus") >"$dir/log" 2>&1
  rc=$?
  set -e
  found=$(find "$dir" -maxdepth 1 -name 'crash-*' -o -maxdepth 1 -name 'leak-*' -o -maxdepth 1 -name 'timeout-*' -o -maxdepth 1 -name 'oom-*' | sort)
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$dir/log" | grep -o '[0-9]*$' || echo "?")
  if [[ $rc -ne 0 || -n $found ]]; then
    echo "fuzz.sh: $t FOUND SOMETHING (exit $rc, $runs runs); log $dir/log" >&2
    [[ -n $found ]] && echo "$found" >&2
    status=1
  else
    echo "fuzz.sh: $t clean: $runs runs in ${secs} s, corpus $(ls "$dir/corpus" | wc -l) files" >&2
  fi
done
exit $status
