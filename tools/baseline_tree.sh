#!/usr/bin/env bash
# Lay out the package of another commit as an importable tree, for before/after runs on one
# machine: PYTHONPATH=DIR python -m warpsph ... runs COMMIT's code (PYTHONPATH comes before the
# editable install's finder), python -m warpsph ... the working tree's.
#
#     tools/baseline_tree.sh 3d8b293 bench_baseline
set -euo pipefail
commit=$1
dir=$2
rm -rf "$dir"
mkdir -p "$dir/src"
git archive "$commit" warpsph kernels scenarios | tar -x -C "$dir/src"
mkdir -p "$dir/warpsph"
cp -r "$dir/src/warpsph/." "$dir/warpsph/"
cp -r "$dir/src/kernels" "$dir/warpsph/kernels"
cp -r "$dir/src/scenarios" "$dir/warpsph/scenarios"
rm -rf "$dir/src"
git rev-parse "$commit" > "$dir/COMMIT"
