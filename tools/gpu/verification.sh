#!/usr/bin/env bash
# The general solver and its 3D verification on one GPU: the kernel,
# multi-material and integration tests on cuda:0, the step's cost before and after the material
# table on the same card, the specimen on the GPU, and the sphere cases too large for the CPU
# (run.json only: their frames are too large to bring back). Results in $OUT/results.tar (packed
# after each step: the device tool brings back at most 8 files), console in $OUT/job.log.
#   BEFORE_TGZ=file  a `git archive` of the earlier commit's warpsph/, kernels/, scenarios/ (benchmarked beside)
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out/results" && out=$(realpath "$out")
res=$out/results
exec > >(tee "$out/job.log") 2>&1
step() { tar -C "$out" -cf "$out/results.tar" results; echo "== $(date +%T) $*"; }
spec() { local name=$1; shift; rm -rf "/tmp/$name"
  timeout "$SPEC_TIMEOUT" python3 -m warpsph scenario specimen --device cuda:0 --quiet --frames 1 --out "/tmp/$name" "$@"
  echo "$name exit $?"; cp "/tmp/$name/run.json" "$res/${name}_run.json" 2>/dev/null
  cp "/tmp/$name/response.csv" "$res/${name}_response.csv" 2>/dev/null
  cp "/tmp/$name/relaxation.csv" "$res/${name}_relaxation.csv" 2>/dev/null; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
step "tests on cuda:0"
timeout 170 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_correction.py tests/test_kinematics.py \
  tests/test_damage.py tests/test_momentum.py tests/test_diagnostics.py tests/test_multimaterial.py \
  tests/test_integration.py tests/test_conservation.py 2>&1 | tail -n 8
step "bench after"
timeout 80 python3 -m warpsph bench --device cuda:0 --particles-total 24321 8342103 --json "$res/bench_cuda_after.json"
if [ -n "${BEFORE_TGZ:-}" ]; then
  step "bench before"
  rm -rf /tmp/before && mkdir -p /tmp/before && tar -C /tmp/before -xzf "$BEFORE_TGZ"
  (cd /tmp/before && timeout 80 python3 -m warpsph bench --device cuda:0 --particles-total 24321 8342103 \
    --json "$res/bench_cuda_before.json")
fi
SPEC_TIMEOUT=${SPEC_TIMEOUT:-150}
step "sphere cases: pore at a = 16 (nu 0.3), inclusion 3x stiffer at 16 (nu 0.25)"
spec pore_a16 --generate cavity --radius-voxels 16 --edge-voxels 80 --boundary exact --relax --hold-transits 10
spec stiff_a16 --generate inclusion --radius-voxels 16 --edge-voxels 80 --boundary exact --relax --hold-transits 10 \
  --matrix-poisson-ratio 0.25 --inclusion-youngs-modulus 15e9 --inclusion-poisson-ratio 0.25 --inclusion-density 2350
step "done"
