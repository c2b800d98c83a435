#!/usr/bin/env bash
# The GPU job of one device call (README, "GPU runs"), most important first so that a call cut
# short still brings back the main numbers: `warpsph bench` of this checkout (both formulations),
# the default bar on cuda:0 for the CPU/CUDA comparison, the same benchmark of an earlier commit
# on the same card if BEFORE names its checkout, the 100M-particle size, an h/dx sweep, and last
# the kernel and verification tests on cuda:0. Results go under $OUT (default ./gpu-out), the
# console under $OUT/job.log. Run from the repository root with warp importable; the package need
# not be installed (python -m warpsph from a checkout finds its own kernels).
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}
mkdir -p "$out" && out=$(realpath "$out")
exec > >(tee "$out/job.log") 2>&1
step() { echo "== $(date +%T) $*"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
sizes="24321 194568 1556544 8342103"
step "bench ulsph"
timeout 200 python3 -m warpsph bench --device cuda:0 --particles-total $sizes --steps 10 --repeats 3 \
  --json "$out/bench_cuda.json"
step "bench tlsph"
timeout 120 python3 -m warpsph bench --device cuda:0 --formulation tlsph --particles-total 24321 8342103 \
  --steps 10 --repeats 3 --json "$out/bench_cuda_tlsph.json"
step "bar 151"
rm -rf /tmp/bar_cuda
timeout 120 python3 -m warpsph scenario bar --particles 151 --device cuda:0 --frames 20 --quiet --out /tmp/bar_cuda
echo "bar exit code $?"
cp /tmp/bar_cuda/profile.csv "$out/profile_cuda.csv"
cp /tmp/bar_cuda/run.json "$out/run_cuda.json"
if [ -n "${BEFORE:-}" ]; then
  step "bench before ($BEFORE)"
  (cd "$BEFORE" && timeout 150 python3 -m warpsph bench --device cuda:0 --particles-total 24321 8342103 \
     --steps 10 --repeats 3 --json "$out/bench_cuda_before.json")
fi
step "bench 100M"
timeout 150 python3 -m warpsph bench --device cuda:0 --particles-total 99618816 --steps 3 --repeats 2 \
  --json "$out/bench_cuda_100M.json"
step "bench h/dx sweep"
timeout 100 python3 -m warpsph bench --device cuda:0 --particles-total 1556544 --h-over-dx 1.5 2.0 3.0 3.5 \
  --steps 10 --repeats 3 --json "$out/bench_cuda_ratio.json"
step "tests on cuda:0"
timeout 200 python3 -m pytest -q -p no:cacheprovider tests/test_spline.py tests/test_correction.py \
  tests/test_damage.py tests/test_momentum.py tests/test_bar_verification.py 2>&1 | tail -n 5
step done
