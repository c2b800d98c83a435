#!/usr/bin/env bash
# The benchmarks on one GPU (README, "GPU runs"), most important first so that a job cut
# short still brings back the main numbers. Every result file is written under $OUT/results and
# packed into $OUT/results.tar after each step (the device tool brings back at most 8 files);
# the console goes to $OUT/job.log. Run from the repository root with warp importable; the
# package need not be installed (python -m warpsph from a checkout finds its own kernels).
#   BEFORE=dir   also benchmark an earlier commit's checkout on the same card (before/after)
#   CAPS="80 64" register caps to benchmark beside the compiler's choice
#   QUICK=1      only 24k and 8.3M particles, no default bar, no h/dx sweep, no 100M (a short job)
#   REST=1       only what QUICK leaves out (a second call on the same warm machine)
#   NO_TUNING=1  skip the block-size and register-cap runs
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}
mkdir -p "$out/results" && out=$(realpath "$out")
res=$out/results
exec > >(tee "$out/job.log") 2>&1
step() { tar -C "$out" -cf "$out/results.tar" results; echo "== $(date +%T) $*"; }
bench() { timeout "$1" python3 -m warpsph bench --device cuda:0 "${@:2}"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
sizes="24321 194568 1556544 8342103"
[ -n "${QUICK:-}" ] && sizes="24321 8342103"
if [ -z "${REST:-}" ]; then
step "bench ulsph"
bench 150 --particles-total $sizes --json "$res/bench_cuda.json"
step "bench ulsph, table refilled every step (no skin)"
bench 100 --particles-total 24321 8342103 --table-skin 0 --json "$res/bench_cuda_skin0.json"
step "bench ulsph, grid walk in every pass (before the neighbour table)"
bench 100 --particles-total 24321 8342103 --neighbour-search grid --json "$res/bench_cuda_grid.json"
if [ -n "${BEFORE:-}" ]; then
  step "bench before ($BEFORE)"
  (cd "$BEFORE" && bench 120 --particles-total 24321 8342103 --json "$res/bench_cuda_before.json")
fi
step "bench tlsph"
bench 100 --formulation tlsph --particles-total 24321 8342103 --json "$res/bench_cuda_tlsph.json"
if [ -n "${QUICK:-}" ]; then
  step "tests on cuda:0"
  timeout 200 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_neighbours.py tests/test_momentum.py \
    tests/test_conservation.py tests/test_bar_verification.py 2>&1 | tail -n 5
fi
if [ -n "${BEFORE:-}" ]; then
  step "bench before, tlsph ($BEFORE)"
  (cd "$BEFORE" && bench 60 --formulation tlsph --particles-total 8342103 --json "$res/bench_cuda_before_tlsph.json")
fi
[ -n "${NO_TUNING:-}" ] && CAPS=" " TUNE_BLOCKS="" || TUNE_BLOCKS="64 128"
for threads in $TUNE_BLOCKS; do  # smaller blocks spread the 24k bar over every SM
  step "bench ulsph, $threads threads per block"
  bench 100 --particles-total 24321 1556544 --block-dim $threads --json "$res/bench_cuda_block$threads.json"
done
for cap in ${CAPS:-80 64}; do  # register caps at the 3 and 4 blocks-of-256-per-SM tiers
  step "bench ulsph, register cap $cap"
  bench 120 --particles-total 24321 8342103 --max-registers $cap --json "$res/bench_cuda_regs$cap.json"
done
fi
if [ -z "${QUICK:-}" ]; then
step "bar 151"
rm -rf /tmp/bar_cuda
timeout 120 python3 -m warpsph scenario bar --particles 151 --device cuda:0 --frames 20 --quiet --out /tmp/bar_cuda
echo "bar exit code $?"
cp /tmp/bar_cuda/profile.csv "$res/profile_cuda.csv"; cp /tmp/bar_cuda/run.json "$res/run_cuda.json"
fi
[ -n "${QUICK:-}" ] && { step done; exit 0; }
step "tests on cuda:0"
timeout 200 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_spline.py tests/test_correction.py \
  tests/test_neighbours.py tests/test_damage.py tests/test_momentum.py tests/test_conservation.py tests/test_bar_verification.py 2>&1 | tail -n 5
step "bench h/dx sweep"
bench 100 --particles-total 1556544 --h-over-dx 1.5 2.0 3.0 3.5 --json "$res/bench_cuda_ratio.json"
step "bench 100M"
bench 150 --particles-total 99618816 --steps 4 --repeats 2 --json "$res/bench_cuda_100M.json" ||
  bench 150 --particles-total 99618816 --steps 4 --repeats 2 --neighbour-search grid --json "$res/bench_cuda_100M_grid.json"
step done
