#!/usr/bin/env bash
# Lists the source files over 800 lines and the functions over 120 lines (the project's size
# limits, docs/conventions.md) under src, include, tests and tools; exits 1 if any. A function is
# counted from the line that opens its body at column 0 ("{" ending a definition line) to the "}"
# at column 0 that closes it. --files-only checks the file limit alone. The CTest test_size runs
# both checks.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
max_file=${MAX_FILE_LINES:-800}
max_fn=${MAX_FUNCTION_LINES:-120}
files_only=0
[ "${1:-}" = "--files-only" ] && files_only=1
status=0
files=$(find src include tests tools -type f \( -name '*.c' -o -name '*.h' -o -name '*.cc' \
  -o -name '*.cpp' \) ! -path 'tests/corpus/*' | sort)
for f in $files; do
  n=$(wc -l < "$f")
  if [ "$n" -gt "$max_file" ]; then
    echo "$f: $n lines (limit $max_file)"
    status=1
  fi
done
[ "$files_only" = 1 ] && exit $status
# shellcheck disable=SC2086
awk -v max="$max_fn" '
  FNR == 1 { cand = 0; start = 0 }
  start == 0 && /^[A-Za-z_]/ && /\(/ && !/^(typedef|struct|enum|union|static const|const)[ \t]/ \
    && !/;[ \t]*$/ { cand = FNR; name = $0 }
  start == 0 && cand > 0 && /;[ \t]*$/ { cand = 0 }
  start == 0 && cand > 0 && /\{[ \t]*$/ { start = cand; cand = 0; next }
  start > 0 && /^\}/ {
    len = FNR - start + 1
    if (len > max) {
      sub(/\(.*/, "", name)
      printf "%s:%d: %s: %d lines (limit %d)\n", FILENAME, start, name, len, max
      bad = 1
    }
    start = 0
  }
  END { exit bad }
' $files || status=1
exit $status
