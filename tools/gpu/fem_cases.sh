#!/usr/bin/env bash
# warpsph's side of tools/fem_compare.py's cases on the card (the 40^3 ones take an hour each on
# a 2-core CPU): each run's run.json, response.csv and first VTU frame (the voxels the FEM reads)
# under $OUT/fem/<case>/; the FEM then runs where scikit-fem is, from the repo root:
#
#     CASES="rigid40 grains40s1" tools/gpu/fem_cases.sh            # on the GPU machine
#     python tools/fem_compare.py rigid40 grains40s1 --reuse --work <the fetched fem folder>
set -uo pipefail
out=${OUT:-gpu-out}; mkdir -p "$out/fem" && out=$(realpath "$out")
exec > >(tee "$out/fem/log.txt") 2>&1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
echo "tree $(git rev-parse HEAD 2>/dev/null)$(git diff --quiet 2>/dev/null || echo +changes)"
python3 tools/fem_compare.py ${CASES:?CASES: the cases of tools/fem_compare.py} --device cuda:0 --sph-only \
  --work "$out/fem"
