#!/usr/bin/env bash
# One device call for the general-solver change (issue 12): the kernel, multi-material and
# scenario tests on cuda:0, the step's cost before and after the material table on the same
# card, and the specimen scenario on the GPU. Results under $OUT; console in $OUT/job.log.
#   BEFORE_TGZ=file  a `git archive` of the earlier commit's warpsph/, kernels/, scenarios/ (benchmarked beside)
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out" && out=$(realpath "$out")
exec > >(tee "$out/job.log") 2>&1
step() { echo "== $(date +%T) $*"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
step "tests on cuda:0"
timeout 240 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_correction.py tests/test_kinematics.py \
  tests/test_damage.py tests/test_momentum.py tests/test_diagnostics.py tests/test_multimaterial.py \
  tests/test_conservation.py tests/test_neighbours.py 2>&1 | tail -n 8
step "bench after"
timeout 120 python3 -m warpsph bench --device cuda:0 --particles-total 24321 8342103 --json "$out/bench_cuda_after.json"
if [ -n "${BEFORE_TGZ:-}" ]; then
  step "bench before"
  rm -rf /tmp/before && mkdir -p /tmp/before && tar -C /tmp/before -xzf "$BEFORE_TGZ"
  (cd /tmp/before && timeout 120 python3 -m warpsph bench --device cuda:0 --particles-total 24321 8342103 \
    --json "$out/bench_cuda_before.json")
  step "bench after, again (order effects)"
  timeout 120 python3 -m warpsph bench --device cuda:0 --particles-total 24321 8342103 --json "$out/bench_cuda_after2.json"
fi
step "specimen, default (24^3 clay box) and a quartz inclusion"
rm -rf /tmp/sp /tmp/spq
timeout 120 python3 -m warpsph scenario specimen --device cuda:0 --quiet --out /tmp/sp; echo "exit $?"
timeout 150 python3 -m warpsph scenario specimen --device cuda:0 --quiet --config docs/examples/quartz_inclusion.toml \
  --out /tmp/spq; echo "exit $?"
for d in sp spq; do cp /tmp/$d/run.json "$out/specimen_${d}_run.json"; cp /tmp/$d/response.csv "$out/specimen_${d}_response.csv"; done
step "done"
