#!/usr/bin/env bash
# Issue 11 "then fit all rows by default": the main command (term-count search on at most 4000
# rows per file, the chosen count refitted on every row, leave-one-file-out error on every row,
# the simulation) on the 8 shared VHB 4910 files and on the three real pairs, with this build's
# deapfit and, with --old, another deapfit binary (e.g. a build of the 4000-row default) in the
# same run. Not run in CI.
#   tools/bench_allrows.sh [--old PATH_TO_OLD_DEAPFIT] [--repeats N]
# Prints the machine and its load, then per case and binary the wall and CPU seconds (user + sys)
# of the whole process (min of the repeats), the chosen term count, C10 and the rows used.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cli=${BUILD_DIR:-$root/build}/deapfit
data=${DEAP_SHARED_DIR:-$root/../shared}/data/vhb4910-zhao
old="" repeats=1
while [ $# -gt 0 ]; do
  case $1 in
    --old) old=$2; shift ;;
    --repeats) repeats=$2; shift ;;
    *) echo "usage: $0 [--old DEAPFIT] [--repeats N]" >&2; exit 2 ;;
  esac
  shift
done
[ -d "$data" ] || { echo "bench_allrows: $data is absent (the shared VHB 4910 files)" >&2; exit 1; }
[ -x "$cli" ] || { echo "bench_allrows: $cli not built (tools/build.sh)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
lu=$data/uniaxial-loading-unloading rx=$data/single-step-relaxation
geom=(--gauge-length 80 --area 22)
echo "machine: $(uname -srm), $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
echo "date: $(date -u '+%Y-%m-%d %H:%M UTC'), commit $(git -C "$root" rev-parse --short HEAD)"
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
summary() { python3 - "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
f = d["fit"]
r = f.get("rows", {})
s = r.get("search")
rows = "rows: %s%s of %s" % ("search %d, " % s["used"] if s else "", "final %d" % r["final"]["used"],
                             r["available"]) if r else "rows: n_observations %d" % f["n_observations"]
print("K=%d C10=%.4f kPa cost=%.6g worst CV %s%%, %s" % (
    len(d["prony"]["terms"]), d["yeoh"]["C10"]["value"] / 1e3, f["cost"],
    "%.3g" % f["prediction_error"]["worst_pct"] if "prediction_error" in f else "-", rows))
PY
}
case_run() { # label binary args...
  local label=$1 bin=$2 best=""
  shift 2
  for _ in $(seq "$repeats"); do
    /usr/bin/time -f '%e %U %S' -o "$tmp/t" "$bin" "$@" "${geom[@]}" -o "$tmp/out.json" --force \
      >/dev/null 2>"$tmp/err" || { cat "$tmp/err" >&2; echo "bench_allrows: failed: $bin $*" >&2; exit 1; }
    best=$(awk -v b="$best" '{w = $1; c = $2 + $3; if (b == "" || c < b + 0) printf "%.2f %.2f\n", c, w; else print b}' "$tmp/t")
  done
  printf '%-26s cpu %6s s wall %6s s  %s\n' "$label" "${best% *}" "${best#* }" "$(summary "$tmp/out.json")"
}
cases=("8 shared files" "0d03_2d5 + 3d0" "0d01_2d0 + 2d0" "0d05_2d0 + 6d0")
args_of() {
  case $1 in
    "8 shared files")
      local a=()
      for f in 0d01_2d0 0d03_2d5 0d05_2d0; do a+=(--tensile "$lu/$f.csv"); done
      for f in 1d5 2d0 3d0 4d0 6d0; do a+=(--relax "$rx/$f.csv"); done
      printf '%s\n' "${a[@]}" ;;
    *) set -- $1; printf '%s\n' --tensile "$lu/$1.csv" --relax "$rx/$3.csv" ;;
  esac
}
for c in "${cases[@]}"; do
  mapfile -t a < <(args_of "$c")
  for b in new ${old:+old}; do
    bin=$cli; [ "$b" = old ] && bin=$old
    case_run "$c [$b]" "$bin" "${a[@]}"
  done
done
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
