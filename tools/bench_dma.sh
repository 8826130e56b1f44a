#!/usr/bin/env bash
# The DMA master curve of the pyvisco example sweep (issue 26; not run in CI): the whole job of
# `deapfit dma FILE` (read, overlap shifts, the term-count search with the shifts refined, WLF
# and Arrhenius) timed REPEATS times, then its report once.
#   tools/bench_dma.sh [REPEATS] [-- extra deapfit dma options]
# Uses the Release tree in $BUILD_DIR (default build/; built if missing) and the sweep in
# $DEAP_SHARED_DIR/data/pyvisco-dma (default ../shared), read in place. Times: min / median / max
# wall seconds of the repeats with the least user + sys CPU seconds beside them (the machine is
# shared; the minimum resists other load).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$root/build}
file=${DEAP_SHARED_DIR:-$root/../shared}/data/pyvisco-dma/freq_user_raw.csv
reps=${1:-3}
[ $# -gt 0 ] && shift
[ "${1:-}" = "--" ] && shift
[ -f "$file" ] || { echo "bench_dma: $file is absent (the shared pyvisco sweep)" >&2; exit 1; }
[[ -x $build/deapfit ]] || BUILD_DIR=$build bash "$root/tools/build.sh" >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg) (1, 5, 15 min); date $(date -u +%FT%TZ)"
echo "commit $(git -C "$root" rev-parse --short HEAD); command: deapfit dma ${file#"$root/"} $*"
for _ in $(seq "$reps"); do
  s=$(date +%s.%N)
  /usr/bin/time -f '%U %S' -a -o "$tmp/cpu" "$build/deapfit" dma "$file" "$@" >"$tmp/out"
  e=$(date +%s.%N)
  echo "$e - $s" | bc
done | sort -g | awk '{a[NR]=$1} END {printf "wall s: %.3f / %.3f / %.3f (min / median / max of %d)", a[1], a[int((NR+1)/2)], a[NR], NR}'
awk '{c = $1 + $2; if (NR == 1 || c < m) m = c} END {printf "; CPU s (least): %.3f\n", m}' "$tmp/cpu"
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
echo
sed -e "s#$root/##g" "$tmp/out"
