#!/usr/bin/env bash
# The throughput before and after a change, each on one machine so that every
# before/after pair shares a card. Earlier commits are laid out under bench_trees/NAME by
# tools/baseline_tree.sh (NAME: base, precompute, grid, fastmath, split), and each runs from its own
# tree (bench_trees/ is ignored by git: copy it to the GPU machine with the tree).
#   PART=bench     the kernel tests on cuda:0, then warpsph bench at 24k and 8.34M particles for the
#                  working tree, the baseline, the tree with IEEE maths everywhere, the
#                  intermediate commits, the tree with fast kinematics too and at 128 threads a block
#   PART=accuracy  the default 151 bar on cuda:0 (tree, baseline, tree with fast kinematics, and damage:
#                  profile.csv, run.json) and the tree's mesh study (widths, exact-solution errors)
#   PART=large     the 99.6M bar, and a 256^3 grain specimen for the tree and the baseline
# Results in $OUT/results.tar (packed after each step: the device tool brings back at most 8
# files), console in $OUT/job.log.
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out/results" && out=$(realpath "$out")
res=$out/results
trees=$(realpath bench_trees)
exec > >(tee "$out/job.log") 2>&1
step() { tar -C "$out" -cf "$out/results.tar" results; echo "== $(date +%T) $*"; }
# in_tree NAME CMD...: run CMD with the package of bench_trees/NAME (PYTHONPATH comes first)
in_tree() { local name=$1; shift; (cd /tmp && PYTHONPATH="$trees/$name" "$@"); }
bench() { local name=$1; shift; timeout "${BENCH_TIMEOUT:-110}" python3 -m warpsph bench --device cuda:0 "$@" \
  --json "$res/$name.json" | tail -n 3; }
bar151() { local name=$1; shift; rm -rf "/tmp/$name"
  timeout 120 "$@" scenario bar --particles 151 --device cuda:0 --quiet --out "/tmp/$name" > /dev/null
  echo "$name exit $?"; cp "/tmp/$name/profile.csv" "$res/${name}_profile.csv"; cp "/tmp/$name/run.json" "$res/${name}_run.json"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
sizes="--particles-total 24321 8342103 --steps ${STEPS:-10}"
# variant NAME: one warpsph bench run at 24k and 8.34M particles; the tree's own settings (tree), an
# earlier commit's tree (base precompute grid fastmath split), or the tree with other settings
variant() {
  case $1 in
  tree) bench bench_tree $sizes ;;
  base|precompute|grid|fastmath|split) in_tree "$1" bench "bench_$1" $sizes ;;
  ieee) bench bench_tree_ieee $sizes --fast-math none ;;
  fastkin) bench bench_tree_fastkin $sizes --fast-math momentum kinematics ;;
  fastall) bench bench_tree_fastall $sizes --fast-math momentum kinematics damage ;;
  block128) bench bench_tree_block128 $sizes --block-dim 128 ;;
  esac
}
start=$SECONDS
case "${PART:-bench}" in
bench)
  if [ "${TESTS:-1}" = 1 ]; then
    step "tests on cuda:0"
    timeout 150 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_spline.py tests/test_correction.py \
      tests/test_kinematics.py tests/test_momentum.py tests/test_neighbours.py tests/test_conservation.py \
      tests/test_multimaterial.py tests/test_bodies.py 2>&1 | tail -n 6
  fi
  # BENCHES in order; one is not started past DEADLINE seconds into the call (the call's limit is 600)
  for name in ${BENCHES:-tree base ieee fastall fastkin split fastmath grid precompute block128}; do
    if [ $((SECONDS - start)) -gt "${DEADLINE:-500}" ]; then echo "not started: $name"; continue; fi
    step "bench: $name"; variant "$name"
  done
  ;;
accuracy)
  step "151 bar: the tree"; bar151 bar151_tree python3 -m warpsph
  step "151 bar: the baseline"; in_tree base bar151 bar151_base python3 -m warpsph
  for passes in kinematics "kinematics damage"; do
    step "151 bar: fast math in momentum and $passes"
    bar151 "bar151_fast_${passes// /_}" python3 -c "import sys, warpsph.core.solver as s
s.set_fast_math(['momentum'] + '$passes'.split())
from warpsph.cli import main; sys.exit(main(sys.argv[1:]))"
  done
  # the mesh study's cases are processes of their own: FAST_PASSES reaches them through a
  # sitecustomize on PYTHONPATH (this job's only), which sets the fast-math passes at start-up
  mkdir -p /tmp/fastsite && printf '%s\n' "import os" "if os.environ.get('FAST_PASSES'):" \
    "    import warpsph.core.solver as s; s.set_fast_math(['momentum'] + os.environ['FAST_PASSES'].split())" \
    > /tmp/fastsite/sitecustomize.py
  for passes in "" ${STUDY_FAST:-}; do
    if [ $((SECONDS - start)) -gt "${DEADLINE:-300}" ]; then echo "not started: mesh study ${passes:-tree}"; continue; fi
    step "mesh study: the tree, fast math in momentum ${passes//_/ }"
    rm -rf /tmp/study && FAST_PASSES="${passes//_/ }" PYTHONPATH=/tmp/fastsite timeout "${STUDY_TIMEOUT:-250}" \
      python3 -m warpsph study mesh --device cuda:0 --jobs 4 --out /tmp/study 2>&1 | grep -v "^  \[" | tail -n 4
    tar -C /tmp -czf "$res/mesh_study_tree${passes:+_fast_$passes}.tar.gz" --exclude='*.vtu' --exclude='*.pvd' study
  done
  ;;
large)
  step "99.6M bar: the tree"; BENCH_TIMEOUT=240 bench bench_tree_100M --particles-total 99618816 --steps 4 --repeats 2
  step "256^3 specimen: the tree"; bench bench_tree_specimen256 --specimen-voxels 256 --steps 10 --repeats 2
  step "256^3 specimen: the baseline"; in_tree base bench bench_base_specimen256 --specimen-voxels 256 --steps 10 --repeats 2
  ;;
esac
step "done"
