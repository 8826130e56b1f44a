#!/usr/bin/env bash
# Issue 11, must-show 1: the all-rows joint 3-term QLV fit of the 8 shared VHB 4910 files
# (5 relaxation + 0d01_2d0, 0d03_2d5, 0d05_2d0; --gauge-length 80 --area 22) against one
# `deapfit predict` pass over the same files, in the same run; with --old CLI, the same fit by
# another deapfit binary (e.g. a build of the stored-Jacobian path) for its time and optimum.
# Not run in CI.
#   tools/bench_qlv_stream.sh [--repeats N] [--old PATH_TO_OLD_DEAPFIT] [--max-rows N]
# Prints the machine and its load, then per run wall and CPU seconds (user + sys) of the whole
# process, min / median / max, the ratio of the minima, and each fit's C10, g, tau and cost.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cli=${BUILD_DIR:-$root/build}/deapfit
data=${DEAP_SHARED_DIR:-$root/../shared}/data/vhb4910-zhao
repeats=3 old="" rows=0
while [ $# -gt 0 ]; do
  case $1 in
    --repeats) repeats=$2; shift ;;
    --old) old=$2; shift ;;
    --max-rows) rows=$2; shift ;;
    *) echo "usage: $0 [--repeats N] [--old DEAPFIT] [--max-rows N]" >&2; exit 2 ;;
  esac
  shift
done
[ -d "$data" ] || { echo "bench_qlv_stream: $data is absent (the shared VHB 4910 files)" >&2; exit 1; }
[ -x "$cli" ] || { echo "bench_qlv_stream: $cli not built (tools/build.sh)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
inputs=()
for f in 0d01_2d0 0d03_2d5 0d05_2d0; do inputs+=(--tensile "$data/uniaxial-loading-unloading/$f.csv"); done
for f in 1d5 2d0 3d0 4d0 6d0; do inputs+=(--relax "$data/single-step-relaxation/$f.csv"); done
geom=(--gauge-length 80 --area 22)

echo "machine: $(uname -srm), $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "date: $(date -u '+%Y-%m-%d %H:%M UTC'), commit $(git -C "$root" rev-parse --short HEAD)"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
# "wall cpu" seconds of one command
run() { /usr/bin/time -f '%e %U %S' -o "$tmp/t" "$@" >/dev/null 2>"$tmp/err" ||
          { cat "$tmp/err" >&2; echo "bench_qlv_stream: failed: $*" >&2; exit 1; }
        awk '{printf "%.3f %.3f\n", $1, $2 + $3}' "$tmp/t"; }
stats() { sort -g | awk '{a[NR]=$1} END {printf "%.3f / %.3f / %.3f", a[1], a[int((NR+1)/2)], a[NR]}'; }
optimum() { python3 - "$1" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
y, p = d["yeoh"], d["prony"]
terms = " ".join("g%d=%.6g tau%d=%.6g s" % (i + 1, t["g"]["value"], i + 1, t["tau"]["value"])
                 for i, t in enumerate(p["terms"]))
print("C10=%.6g kPa C20=%.6g kPa C30=%.6g kPa %s cost=%.9g, %d iterations, %s" % (
    y["C10"]["value"] / 1e3, y["C20"]["value"] / 1e3, y["C30"]["value"] / 1e3, terms,
    d["fit"]["cost"], d["fit"]["iterations"], d["fit"]["termination"]))
EOF
}
bench() { # label binary json
  local label=$1 bin=$2 json=$3
  : > "$tmp/$label"
  for _ in $(seq "$repeats"); do
    run "$bin" fit "${inputs[@]}" "${geom[@]}" --prony-terms 3 --no-prediction-error --max-rows "$rows" \
      -o "$json" --force >> "$tmp/$label"
  done
  echo "$label fit (--max-rows $rows): wall $(cut -d' ' -f1 "$tmp/$label" | stats) s, cpu $(cut -d' ' -f2 "$tmp/$label" | stats) s"
  echo "  optimum: $(optimum "$json")"
}
bench new "$cli" "$tmp/new.json"
: > "$tmp/predict"
for _ in $(seq "$repeats"); do run "$cli" predict "$tmp/new.json" "${inputs[@]}" "${geom[@]}" >> "$tmp/predict"; done
echo "predict pass (all rows): wall $(cut -d' ' -f1 "$tmp/predict" | stats) s, cpu $(cut -d' ' -f2 "$tmp/predict" | stats) s"
ratio() { paste <(sort -g -k"$1" "$tmp/new" | head -1) <(sort -g -k"$1" "$tmp/predict" | head -1) |
            awk -v c="$1" '{printf "%.1fx", $c / $(c + 2)}'; }
echo "ratio fit / predict (minima): wall $(ratio 1), cpu $(ratio 2)"
if [ -n "$old" ]; then
  bench old "$old" "$tmp/old.json"
  echo "speed-up against the old binary (minima): wall $(paste <(sort -g "$tmp/old" | head -1) <(sort -g "$tmp/new" | head -1) | awk '{printf "%.1fx", $1 / $3}')"
fi
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
