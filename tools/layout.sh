#!/usr/bin/env bash
# The source tree's layout for README.md: every file of src/, src/cli/ and include/deapfit/ with
# the first sentence of the comment that opens it. A file that opens with no comment is an error
# (exit 1), so the listing always names every file. Used by README.md's generated block "layout"
# (tools/readme.sh).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
status=0
for f in include/deapfit/*.h include/deapfit/*.h.in src/*.h src/*.c src/*.cc src/cli/*.h src/cli/*.c; do
  [[ -e $f ]] || continue
  # the opening comment's text up to its first full stop (or its end), on one line
  line=$(awk '
    NR == 1 && !/^(\/\*|\/\/)/ { exit }
    {
      t = $0
      sub(/^(\/\*+|\/\/+) ?/, "", t); sub(/^ *\* ?/, "", t); sub(/^ *\/\/ ?/, "", t)
      closed = sub(/ *\*\/.*$/, "", t)
      text = text (text == "" ? "" : " ") t
      if (match(text, /\.( |$)/)) { text = substr(text, 1, RSTART); exit }
      if (text ~ /:$/) { sub(/:$/, "", text); exit }
      if (closed || NR > 6) exit
    }
    END { if (length(text) > 150) text = substr(text, 1, 147) "..."; print text }' "$f")
  if [[ -z $line ]]; then
    echo "layout.sh: $f opens with no comment saying what it is" >&2
    status=1
    continue
  fi
  printf '%-30s %s\n' "$f" "$line"
done
exit $status
