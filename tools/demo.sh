#!/usr/bin/env bash
# Set up, build, and run the main job on the bundled synthetic sample data: fit both files
# jointly, write fits/vhb4910-synthetic.json (this script's own output, replaced on every run),
# and simulate the default generator scene on the fitted parameters.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh"
bash "$root/tools/build.sh" >/dev/null
cd "$root"
exec ./build/deapfit datasets/vhb4910-synthetic/tensile.csv datasets/vhb4910-synthetic/relax.csv \
  -o fits/vhb4910-synthetic.json --force "$@"
