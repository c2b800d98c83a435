#!/usr/bin/env bash
# The whole GPU job of one device call (see README, "GPU runs"): the kernel and verification
# tests on cuda:0, then the default bar on cuda:0. Results go under $OUT (default ./gpu-out).
# Usage on the CUDA machine, from the repository root, with warp importable:
#   bash tools/gpu_job.sh
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}
mkdir -p "$out"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$out/gpu.txt"
python3 -m pytest -q -p no:cacheprovider tests/test_spline.py tests/test_correction.py tests/test_damage.py \
  tests/test_momentum.py tests/test_bar_verification.py 2>&1 | tail -n 30 | tee "$out/pytest_cuda.txt"
rm -rf /tmp/bar_cuda
python3 -m warpsph scenario bar --particles 151 --device cuda:0 --frames 20 --quiet --out /tmp/bar_cuda
echo "exit code $?"
cp /tmp/bar_cuda/profile.csv "$out/profile_cuda.csv"
cp /tmp/bar_cuda/centre.csv "$out/centre_cuda.csv"
cp /tmp/bar_cuda/run.json "$out/run_cuda.json"
python3 - "$out/run_cuda.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("device", r["device_name"], "loop wall", round(r["loop_wall_time_s"], 3), "s,",
      f"{r['particle_steps_per_s']:.3g} particle-steps/s, steps {r['derived']['steps']}")
PY
