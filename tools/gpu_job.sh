#!/usr/bin/env bash
# The GPU job of one device call (README, "GPU runs"): the kernel and verification tests on
# cuda:0, the default bar on cuda:0, and `warpsph bench` over sizes and h/dx; if BEFORE names a
# checkout of an earlier commit, the same benchmark of that commit on the same card. Results go
# under $OUT (default ./gpu-out). Run from the repository root with warp importable; the
# package need not be installed (python -m warpsph from a checkout finds its own kernels).
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}
mkdir -p "$out" && out=$(realpath "$out")
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$out/gpu.txt"
python3 -m pytest -q -p no:cacheprovider tests/test_spline.py tests/test_correction.py tests/test_damage.py \
  tests/test_momentum.py tests/test_bar_verification.py 2>&1 | tail -n 5 | tee "$out/pytest_cuda.txt"
rm -rf /tmp/bar_cuda
python3 -m warpsph scenario bar --particles 151 --device cuda:0 --frames 20 --quiet --out /tmp/bar_cuda
echo "bar exit code $?"
cp /tmp/bar_cuda/profile.csv "$out/profile_cuda.csv"
cp /tmp/bar_cuda/run.json "$out/run_cuda.json"
python3 -m warpsph bench --device cuda:0 --particles-total 24321 194568 1556544 8342103 --steps 5 --repeats 3 \
  --json "$out/bench_cuda.json"
if [ -n "${BEFORE:-}" ]; then
  (cd "$BEFORE" && python3 -m warpsph bench --device cuda:0 --particles-total 24321 1556544 8342103 \
     --steps 5 --repeats 3 --json "$out/bench_cuda_before.json")
fi
python3 -m warpsph bench --device cuda:0 --particles-total 1556544 --h-over-dx 1.5 2.0 3.0 3.5 \
  --steps 5 --repeats 3 --json "$out/bench_cuda_ratio.json"
python3 -m warpsph bench --device cuda:0 --particles-total 99618816 --steps 3 --repeats 2 \
  --json "$out/bench_cuda_100M.json"
