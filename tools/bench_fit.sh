#!/usr/bin/env bash
# Fit benchmarks of issues 2 and 3 against scipy, in one run on one machine (not run in CI):
#   tools/bench_fit.sh [--no-joint] [--joint-auto]
# Builds a Release tree in $BUILD_DIR (default build-bench/), prints the machine, then
#  1. bench_fit: deap_fit per backend (lm, gsl, ceres) on synthetic Yeoh data at 1e3, 1e4, 1e5
#     rows, and bench_fit_scipy.py: scipy.optimize.least_squares on the same CSV files; ratios.
#  2. bench_joint (lm; gsl and ceres at 3 terms): the joint QLV fit of the 5 Zhao relaxation
#     files + 3 loading-unloading files at several downsampling settings with their error on the
#     full data, and bench_joint_scipy.py on the same reduced rows; ratio. --joint-auto adds the
#     auto term selection (minutes on the full data).
# Temporary data go to a mktemp directory (removed at the end); the Zhao files are read in place.
# Times are minima over repeats: the machine may be shared, and the minimum resists other load.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$root/build-bench}
shared=${DEAP_SHARED_DIR:-$root/../shared}/data/vhb4910-zhao
joint=1 joint_terms=3
for a in "$@"; do
  case $a in
    --no-joint) joint=0 ;;
    --joint-auto) joint_terms=all ;;
    *) echo "usage: $0 [--no-joint] [--joint-auto]" >&2; exit 2 ;;
  esac
done
BUILD_DIR=$build BUILD_TYPE=Release bash "$root/tools/build.sh" >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# numpy's BLAS must not inherit tuning meant for another OpenBLAS build
py() { env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE /usr/bin/python3 "$@"; }

echo "== machine"
uname -a
echo "nproc: $(nproc)"
grep -m1 'model name' /proc/cpuinfo || true
echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "commit: $(git -C "$root" rev-parse --short HEAD)$(git -C "$root" diff --quiet || echo ' (dirty tree)')"
echo

echo "== issue 2: Yeoh fit, deap_fit vs scipy.optimize.least_squares (same CSV files)"
"$build/bench_fit" "$tmp" 20 | tee "$tmp/c.txt"
echo
echo "== issue 2 again, both sides with glibc malloc told to keep freed memory (no trimming, no"
echo "   mmap per allocation): repeated fits then stop paying page faults (expensive on this VM)"
malloc_env=(MALLOC_TRIM_THRESHOLD_=1000000000 MALLOC_MMAP_THRESHOLD_=1000000000 MALLOC_TOP_PAD_=100000000)
env "${malloc_env[@]}" "$build/bench_fit" "$tmp" 20 | tee "$tmp/c_malloc.txt"
echo
py "$root/tools/bench_fit_scipy.py" "$tmp/c.txt" 20
echo
echo "== scipy vs ours, both with the same malloc settings"
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE "${malloc_env[@]}" /usr/bin/python3 \
  "$root/tools/bench_fit_scipy.py" "$tmp/c_malloc.txt" 20
echo

if ((joint)); then
  echo "== issue 3: joint QLV fit of 5 relaxation + 3 loading-unloading files"
  "$build/bench_joint" "$shared" "$tmp" 3 lm "$joint_terms" | tee "$tmp/j.txt"
  for b in gsl ceres; do
    "$build/bench_joint" "$shared" "$tmp" 3 "$b" 3 | grep -E '^(joint|selection_fit)'
  done
  echo
  py "$root/tools/bench_joint_scipy.py" "$tmp/j.txt"
fi
