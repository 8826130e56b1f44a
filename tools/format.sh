#!/usr/bin/env bash
# Applies the project's style (.clang-format: 100 columns, includes left in their order) in place
# to every C/C++ source and header under src, include, tests and tools. Run from anywhere;
# CLANG_FORMAT overrides the binary. The coordinator runs it after merges, not each helper.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
find src include tests tools -type f \( -name '*.c' -o -name '*.h' -o -name '*.cc' -o -name '*.cpp' \
  -o -name '*.h.in' \) ! -path 'tests/corpus/*' -print0 | xargs -0 "${CLANG_FORMAT:-clang-format}" -i
