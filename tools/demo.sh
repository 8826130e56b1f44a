#!/usr/bin/env bash
# Set up, build, and run the main job on the bundled synthetic sample data: fit both files
# jointly, write build/demo/vhb4910-synthetic.json,
# and simulate the default generator scene on the fitted parameters.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh"
bash "$root/tools/build.sh" >/dev/null
cd "$root"
mkdir -p build/demo
# The parameter file goes to build/demo/ (fits/vhb4910-synthetic.json is the committed copy made
# by the same command: this script never rewrites a tracked file).
exec ./build/deapfit datasets/vhb4910-synthetic/tensile.csv datasets/vhb4910-synthetic/relax.csv \
  -o build/demo/vhb4910-synthetic.json --force "$@"
