#!/usr/bin/env bash
# Side by side: the 8-file fit of the shared VHB 4910 files (`deapfit fit --tensile 3 --relax 5`,
# every default: AICc term count, every row, leave-one-file-out prediction error) by two builds,
# CPU seconds (user + sys, GNU time), final cost, C10, the 1d5 prediction error; then the new
# build's per-fold iterations, passes and terminations (build/bench_fold). Not a test.
#   tools/bench_fold.sh OLD_BUILD_DIR NEW_BUILD_DIR [REPEATS]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
old=$1 new=$2 reps=${3:-1}
D=$root/../shared/data/vhb4910-zhao
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
args=()
for f in 0d01_2d0 0d03_2d5 0d05_2d0; do args+=(--tensile "$D/uniaxial-loading-unloading/$f.csv"); done
for f in 1d5 2d0 3d0 4d0 6d0; do args+=(--relax "$D/single-step-relaxation/$f.csv"); done
for rep in $(seq "$reps"); do
  for tree in old new; do
    bin=$old; [ $tree = new ] && bin=$new
    /usr/bin/time -f "%U %S" -o "$out/t" "$bin/deapfit" fit \
      "${args[@]}" \
      --gauge-length 80 --area 22 -o "$out/$tree.json" --force >/dev/null 2>&1 || true
    python3 - "$tree" "$out/t" "$out/$tree.json" <<'PY'
import json, sys
tree, tfile, jfile = sys.argv[1:]
u, s = map(float, open(tfile).read().split()[-2:])
j = json.load(open(jfile))
f = j["fit"]
names = [p["name"] for p in j["parameters"]] if isinstance(j.get("parameters"), list) else None
pe = {e["path"].split("/")[-1]: e for e in f["prediction_error"]["per_file"]}
c10 = j["yeoh"]["C10"]["value"] if isinstance(j["yeoh"]["C10"], dict) else j["yeoh"]["C10"]
e15 = pe["1d5.csv"]
print(f"{tree}: CPU {u+s:6.2f} s  cost {f.get('cost')}  C10 {c10}  1d5 pred {e15['rms_pct']:.4f} %"
      f"  {'' if e15.get('converged', True) else 'NOT converged'}  worst {f['prediction_error']['worst_pct']:.4f} %")
PY
  done
done
"$new/bench_fold" "$D"
