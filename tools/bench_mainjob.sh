#!/usr/bin/env bash
# The real jobs on the shared VHB 4910 files, two binaries side by side in one run (issue 22):
#   main   the main command on 3 tensile + 5 relaxation files, with the leave-one-file-out error
#   plot   the main command on all 13 files with --plot
#   fit    `fit --prony-terms 3 --no-prediction-error` on the 8 files, and one `predict` pass of
#          its parameter file over the same files (the fit's cost in predict passes)
# For each: wall and CPU (user + sys) seconds from GNU time, the load average before it, and (main)
# the per-file prediction errors of both binaries with their largest difference. The machine
# (nproc, CPU model, kernel) and the commit are printed first. Other users of the CPU show in the
# wall times, not in the CPU times: compare CPU when the load is high. Not a test (minutes).
#   tools/bench_mainjob.sh OLD_DEAPFIT NEW_DEAPFIT [main|plot|fit]...   (default: all three)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 2 ] || { echo "usage: $0 OLD_DEAPFIT NEW_DEAPFIT [main|plot|fit]..." >&2; exit 2; }
old=$1 new=$2
shift 2
jobs=("$@")
[ ${#jobs[@]} -gt 0 ] || jobs=(main plot fit)
D=${DEAP_SHARED_DATA:-$root/../shared/data}/vhb4910-zhao
[ -d "$D" ] || { echo "$0: no shared data at $D" >&2; exit 2; }
for b in "$old" "$new"; do [ -x "$b" ] || { echo "$0: $b is not executable" >&2; exit 2; }; done
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

echo "machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(uname -srm)"
echo "commit:  $(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo '?')$(git -C "$root" diff --quiet 2>/dev/null || echo ' (uncommitted changes)')"
echo "old:     $old"
echo "new:     $new"
echo "date:    $(date -u '+%Y-%m-%d %H:%M UTC')"

main_args=()
for f in 0d01_2d0 0d03_2d5 0d05_2d0; do main_args+=(--tensile "$D/uniaxial-loading-unloading/$f.csv"); done
for f in 1d5 2d0 3d0 4d0 6d0; do main_args+=(--relax "$D/single-step-relaxation/$f.csv"); done
all_args=()
for f in "$D"/uniaxial-loading-unloading/*.csv; do all_args+=(--tensile "$f"); done
for f in "$D"/single-step-relaxation/*.csv; do all_args+=(--relax "$f"); done
geo=(--gauge-length 80 --area 22)

# run LABEL TAG CMD...: time one command, print a line, keep its stdout in $out/TAG.out
run() {
  local label=$1 tag=$2
  shift 2
  local load
  load=$(cut -d' ' -f1-3 /proc/loadavg)
  local rc=0
  /usr/bin/time -f "%e %U %S" -o "$out/$tag.time" "$@" >"$out/$tag.out" 2>"$out/$tag.err" || rc=$?
  read -r wall user sys < <(tail -1 "$out/$tag.time")
  printf '  %-34s wall %7.2f s  CPU %7.2f s  (load before %s)%s\n' "$label" "$wall" \
    "$(echo "$user + $sys" | bc)" "$load" "$([ $rc -eq 0 ] || echo "  exit $rc")"
}

for job in "${jobs[@]}"; do
  case $job in
  main)
    echo "main command, 3 tensile + 5 relaxation files, leave-one-file-out error on:"
    echo "  deapfit --tensile 0d01_2d0 0d03_2d5 0d05_2d0 --relax 1d5 2d0 3d0 4d0 6d0 --gauge-length 80 --area 22 -o OUT.json"
    for which in old new; do
      bin=$old; [ $which = new ] && bin=$new
      run "$which" "main-$which" "$bin" "${main_args[@]}" "${geo[@]}" -o "$out/main-$which.json" --force
    done
    python3 - "$out/main-old.json" "$out/main-new.json" <<'PY'
import json, sys
def pe(path):
    try:
        return [(e["path"].split("/")[-1], e["rms_pct"]) for e in json.load(open(path))["fit"]["prediction_error"]["per_file"]]
    except Exception as ex:
        return None
a, b = pe(sys.argv[1]), pe(sys.argv[2])
if a and b:
    print("  prediction error, % of peak (old -> new):")
    for (n, x), (_, y) in zip(a, b):
        print(f"    {n:14s} {x:8.4f} -> {y:8.4f}  ({y - x:+.4f})")
    print(f"  largest change {max(abs(y - x) for (_, x), (_, y) in zip(a, b)):.4f} points")
PY
    ;;
  plot)
    echo "main command, all 13 files, with --plot:"
    for which in old new; do
      bin=$old; [ $which = new ] && bin=$new
      run "$which" "plot-$which" "$bin" "${all_args[@]}" "${geo[@]}" -o "$out/plot-$which.json" --plot "$out/plot-$which"
    done
    ;;
  fit)
    echo "fit alone (--prony-terms 3 --no-prediction-error, 8 files) and one predict pass of its result:"
    for which in old new; do
      bin=$old; [ $which = new ] && bin=$new
      run "$which fit" "fit-$which" "$bin" fit "${main_args[@]}" "${geo[@]}" --prony-terms 3 \
        --no-prediction-error -o "$out/fit-$which.json"
      run "$which predict" "predict-$which" "$bin" predict "$out/fit-$which.json" "${main_args[@]}" "${geo[@]}"
    done
    ;;
  *) echo "$0: unknown job '$job' (main, plot, fit)" >&2; exit 2 ;;
  esac
done
