#!/usr/bin/env bash
# The step's cost of the working tree against an earlier commit's, on one card in one call, and
# the CUDA kernel tests of the working tree. Lay the earlier tree out first, in an ignored folder
# inside the checkout so that it travels with it:
#
#     tools/baseline_tree.sh <commit> .bench-base
#     BASE=.bench-base tools/gpu/compare_trees.sh        # on the GPU machine, from the repo root
#
# Each case is timed base, tree, base, tree (alternating, so that a clock that drifts during the
# call shows as a spread, not as a difference). Results: $OUT/compare/*.json, packed into
# $OUT/compare.tar after each step; the console in $OUT/compare.log.
#   SIZES="24321 8342103"   bar sizes;  VOXELS="48"   grain-specimen edges;  TESTS=0  skip the tests
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out/compare" && out=$(realpath "$out")
res=$out/compare
base=$(realpath "${BASE:?BASE: the folder tools/baseline_tree.sh laid out}")
exec > >(tee "$out/compare.log") 2>&1
step() { tar -C "$out" -cf "$out/compare.tar" compare; echo "== $(date +%T) $*"; }
sizes=${SIZES:-"24321 8342103"}
voxels=${VOXELS:-48}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
echo "base $(cat "$base/COMMIT"), tree $(git rev-parse HEAD 2>/dev/null)$(git diff --quiet 2>/dev/null || echo +changes)"
if [ "${TESTS:-1}" != 0 ]; then
  step "kernel tests on cuda:0"
  timeout 300 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_kinematics.py tests/test_damage.py \
    tests/test_momentum.py tests/test_objectivity.py tests/test_bodies.py tests/test_multimaterial.py \
    tests/test_conservation.py 2>&1 | tail -n 12
fi
for round in 1 2; do
  for which in base tree; do
    step "bench $which, round $round"
    if [ $which = base ]; then dir=$base; else dir=.; fi
    (cd "$dir" && timeout 240 python3 -m warpsph bench --device cuda:0 --particles-total $sizes \
      --json "$res/bars_${which}_${round}.json")
    (cd "$dir" && timeout 240 python3 -m warpsph bench --device cuda:0 --specimen-voxels $voxels \
      --json "$res/specimen_${which}_${round}.json")
  done
done
step "done"
