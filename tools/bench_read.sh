#!/usr/bin/env bash
# Reading benchmark of issue 11 (not run in CI): the floor of this machine (read + memchr; strtod
# over the numbers), deapfit's reader, a whole purely hyperelastic `deapfit fit`, and
# pandas.read_csv, on one 1e6-row synthetic tensile file.
#   tools/bench_read.sh [ROWS] [REPEATS]
# Uses the Release tree in $BUILD_DIR (default build/; built if missing). With BASE_BUILD_DIR set
# to a Release tree of another commit (the baseline), its bench_read and `deapfit fit` run too,
# interleaved with this tree's repeat by repeat so that both see the same load. The CSV is written to a
# mktemp directory by `deapfit synth` and removed at the end; never commit it. Times: min, median
# and max of REPEATS runs (default 7); the minimum resists other load on a shared machine.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$root/build}
rows=${1:-1000000}
reps=${2:-7}
[[ -x $build/deapfit && -x $build/bench_read ]] || BUILD_DIR=$build bash "$root/tools/build.sh" >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
csv=$tmp/big.csv
"$build/deapfit" synth "$root/fits/vhb4910-synthetic.json" --protocol tensile --points "$rows" \
  -o "$csv" >/dev/null
echo "machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg) (1, 5, 15 min); date $(date -u +%FT%TZ)"
echo "file: $rows rows, $(stat -c %s "$csv") bytes; commit $(git -C "$root" rev-parse --short HEAD)"
base=${BASE_BUILD_DIR:-}
trees=("$build")
[[ -n $base ]] && trees+=("$base")
for tree in "${trees[@]}"; do
  echo "tree: $tree"
  "$tree/bench_read" "$csv" "$reps"
done
# whole process: read + purely hyperelastic fit + parameter file (wall and user+system CPU)
for ((k = 0; k < reps; k++)); do
  for t in "${!trees[@]}"; do
    /usr/bin/time -f '%e %U %S %M' -a -o "$tmp/fit$t.times" \
      "${trees[$t]}/deapfit" fit --tensile "$csv" -o "$tmp/fit$t.json" --force 2>/dev/null >/dev/null
  done
done
for t in "${!trees[@]}"; do
  wall=$(awk '{print $1}' "$tmp/fit$t.times" | sort -g | tr '\n' ' ')
  cpu=$(awk '{print $2 + $3}' "$tmp/fit$t.times" | sort -g | head -1)
  rss=$(awk '{print $4}' "$tmp/fit$t.times" | sort -g | tail -1)
  echo "$wall" | awk -v n="$reps" -v c="$cpu" -v m="$rss" -v tree="${trees[$t]}" '{
    printf "bench=read what=deapfit_fit tree=%s repeats=%d min_s=%.4f median_s=%.4f max_s=%.4f cpu_min_s=%.4f peak_rss_kB=%d\n",
      tree, n, $1, $(int(n/2)+1), $n, c, m}'
done
[[ -n $base ]] && { cmp -s "$tmp/fit0.json" "$tmp/fit1.json" && echo "parameter files: identical" ||
  echo "parameter files: DIFFER"; }
if /usr/bin/python3 -c 'import pandas' 2>/dev/null; then
  /usr/bin/python3 - "$csv" "$reps" <<'PY'
import sys, time
import pandas as pd
path, reps = sys.argv[1], int(sys.argv[2])
t, c = [], []
for _ in range(reps):
    t0, c0 = time.perf_counter(), time.process_time()
    df = pd.read_csv(path)
    t.append(time.perf_counter() - t0)
    c.append(time.process_time() - c0)
t.sort()
print(f"bench=read what=pandas.read_csv pandas={pd.__version__} rows={len(df)} repeats={reps} "
      f"min_s={t[0]:.4f} median_s={t[reps // 2]:.4f} max_s={t[-1]:.4f} cpu_min_s={min(c):.4f}")
PY
else
  echo "pandas not installed (tools/setup.sh --bench installs python3-pandas)"
fi
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
