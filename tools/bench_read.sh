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
# whole process: read + purely hyperelastic fit + parameter file: wall, and user+system CPU of
# the child from getrusage (microseconds; GNU time prints only 10 ms), trees interleaved
/usr/bin/python3 - "$csv" "$reps" "$tmp" "${trees[@]}" <<'PY'
import resource, subprocess, sys, time
csv, reps, tmp, trees = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]
wall = {t: [] for t in trees}
cpu = {t: [] for t in trees}
rss = {t: 0 for t in trees}
for _ in range(reps):
    for i, t in enumerate(trees):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([t + "/deapfit", "fit", "--tensile", csv, "-o", f"{tmp}/fit{i}.json", "--force"],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        wall[t].append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu[t].append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        rss[t] = max(rss[t], r1.ru_maxrss)
for t in trees:
    w = sorted(wall[t])
    print(f"bench=read what=deapfit_fit tree={t} repeats={reps} min_s={w[0]:.4f} "
          f"median_s={w[reps // 2]:.4f} max_s={w[-1]:.4f} cpu_min_s={min(cpu[t]):.4f} "
          f"peak_rss_kB={rss[t]}")
PY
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
