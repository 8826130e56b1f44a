#!/usr/bin/env bash
# Set up, build, and run the main job on the bundled synthetic sample data.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/tools/setup.sh"
bash "$root/tools/build.sh" >/dev/null
cd "$root"
exec ./build/deapfit datasets/vhb4910-synthetic/tensile.csv datasets/vhb4910-synthetic/relax.csv "$@"
