#!/usr/bin/env bash
# README.md's example outputs, generated from real runs so they cannot go stale.
#
#   tools/readme.sh --write [--all]   rewrite every generated block of README.md (and docs/*.md)
#   tools/readme.sh --check [--all]   exit 1 with a diff when a block differs from a fresh run
#
# A generated block is a Markdown comment, an indented code block and an end comment:
#
#   <!-- readme: id=NAME; keep=ERE [; shared] -->
#       ./build/deapfit ARGS...          (the command, as a user types it; '\' continues a line)
#
#       ...output lines kept...
#   <!-- /readme -->
#
# The command (the indented lines up to the first blank line; lines starting 'D=' or 'R=' set
# shell variables) runs from the repository root with ./build/deapfit replaced by $DEAPFIT
# (default build/deapfit) and /tmp/ by a fresh temporary directory (named /tmp/ again in the
# output). Its standard output, then its standard error, are filtered: the lines matching the
# ERE `keep` are kept in order, and a run of dropped lines between two kept ones becomes one
# '...' line. A block marked `shared` needs ../shared (the third-party data): --write regenerates
# it only when ../shared is there, --check compares it only with --all (it is slow).
# Without --all, --check also compares the README's command table with `deapfit --help`: every
# command the program lists must have a row, and every row a command.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
mode=${1:-}
all=0
[[ ${2:-} == --all ]] && all=1
case "$mode" in --write | --check) ;; *)
  echo "usage: tools/readme.sh --write|--check [--all]" >&2
  exit 2
  ;;
esac
if [[ $mode == --check && -n ${DEAP_SANITIZED:-} ]]; then
  echo "readme.sh: skipped under the sanitizers (the Release suite runs it)"
  exit 77
fi
DEAPFIT=${DEAPFIT:-$root/build/deapfit}
[[ -x $DEAPFIT ]] || { echo "readme.sh: $DEAPFIT is not built" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
status=0

# run_block KEEP CMDFILE: the filtered output of the command in CMDFILE, indented by 4.
run_block() {
  local keep=$1 cmdfile=$2 tmp
  tmp=$(mktemp -d "$work/run.XXXXXX")
  local script
  script=$(sed -e 's/^    //' "$cmdfile" |
    sed -e "s#\\./build/deapfit#\"\$DEAPFIT\"#g" -e "s#/tmp/#$tmp/#g")
  (cd "$root" && DEAPFIT=$DEAPFIT bash -c "$script" >"$tmp/.out" 2>"$tmp/.err") || true
  # wall-clock timings ("...; 6.11 s):") differ between runs: dropped
  cat "$tmp/.out" "$tmp/.err" | sed -e "s#$tmp/#/tmp/#g" -e "s#$root/##g" \
    -E -e 's/; [0-9.]+(e[-+]?[0-9]+)? s\):$/):/' |
    awk -v keep="$keep" '
      $0 ~ keep { if (skipped && kept) print "..."; print; kept = 1; skipped = 0; next }
      { skipped = 1 }' |
    sed -e 's/^/    /' -e 's/ *$//'
}

# process FILE: FILE with every generated block regenerated, on standard output.
process() {
  local file=$1 line inblock=0 keep="" shared=0 id="" cmdfile="$work/cmd" phase=0
  while IFS= read -r line || [[ -n $line ]]; do
    if ((inblock == 0)); then
      printf '%s\n' "$line"
      if [[ $line =~ ^\<!--\ readme:\ id=([A-Za-z0-9_-]+)\;\ keep=(.*)\ --\>$ ]]; then
        id=${BASH_REMATCH[1]}
        keep=${BASH_REMATCH[2]}
        shared=0
        if [[ $keep =~ ^(.*)\ \;\ shared$ ]]; then
          keep=${BASH_REMATCH[1]}
          shared=1
        fi
        inblock=1
        phase=0
        : >"$cmdfile"
        : >"$work/old"
      fi
      continue
    fi
    if [[ $line == '<!-- /readme -->' ]]; then
      local regen=1
      if ((shared)) && { [[ ! -d $root/../shared/data ]] || { [[ $mode == --check ]] && ((!all)); }; }; then
        regen=0
      fi
      cat "$cmdfile"
      echo
      if ((regen)); then
        echo "readme.sh: running block '$id'" >&2
        run_block "$keep" "$cmdfile"
      else
        cat "$work/old"
      fi
      printf '%s\n' "$line"
      inblock=0
      continue
    fi
    if ((phase == 0)); then
      if [[ -z $line ]]; then
        [[ -s $cmdfile ]] && phase=1
      else
        printf '%s\n' "$line" >>"$cmdfile"
      fi
    else
      printf '%s\n' "$line" >>"$work/old"
    fi
  done <"$file"
  if ((inblock)); then
    echo "readme.sh: $file: block '$id' has no '<!-- /readme -->'" >&2
    return 1
  fi
}

for rel in README.md docs/simulator.md docs/model.md; do
  f=$root/$rel
  [[ -f $f ]] || continue
  grep -q '^<!-- readme: ' "$f" || continue
  process "$f" >"$work/new"
  if [[ $mode == --write ]]; then
    if ! cmp -s "$f" "$work/new"; then
      cp "$work/new" "$f.readme-tmp" && mv "$f.readme-tmp" "$f"
      echo "readme.sh: $rel rewritten" >&2
    fi
  elif ! diff -u --label "$rel (committed)" --label "$rel (fresh run)" "$f" "$work/new"; then
    echo "readme.sh: $rel differs from a fresh run: run 'tools/readme.sh --write' and commit" >&2
    status=1
  fi
done

if [[ $mode == --check ]]; then
  # The command table against the program's own list ("COMMAND: main, fit, ..." in --help).
  listed=$("$DEAPFIT" --help | sed -n 's/.*(COMMAND: \(.*\))\..*/\1/p' | tr -d ' ' | tr ',' '\n' |
    grep -v -x -e main -e batch | sort -u)
  table=$(sed -n '/^## Commands/,/^## [A-Z]/p' "$root/README.md" |
    sed -n -E 's/^\| `deapfit ([a-z]+)[ `].*/\1/p' | sort -u)
  if [[ -z $listed ]]; then
    echo "readme.sh: 'deapfit --help' lists no commands" >&2
    status=1
  elif [[ $listed != "$table" ]]; then
    echo "readme.sh: README.md's command table and 'deapfit --help' differ:" >&2
    diff <(echo "$table") <(echo "$listed") | sed -n 's/^</  only in README: /p; s/^>/  only in deapfit --help: /p' >&2
    status=1
  fi
fi
exit $status
