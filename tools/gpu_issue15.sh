#!/usr/bin/env bash
# Device calls for the throughput work of issue 15, each on one warm machine so that every
# before/after pair shares a card. Earlier commits are laid out under bench_trees/NAME by
# tools/baseline_tree.sh (NAME: base, precompute, grid, fastmath, split), and each runs from its own
# tree.
#   PART=bench     the kernel tests on cuda:0, then warpsph bench at 24k and 8.34M particles for the
#                  working tree, the baseline, the tree with IEEE maths everywhere, the
#                  intermediate commits, the tree with fast kinematics too and at 128 threads a block
#   PART=accuracy  the default 151 bar on cuda:0 (tree, baseline, tree with fast kinematics:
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
case "${PART:-bench}" in
bench)
  step "tests on cuda:0"
  timeout 150 python3 -m pytest -q -p no:cacheprovider -k cuda tests/test_spline.py tests/test_correction.py \
    tests/test_kinematics.py tests/test_momentum.py tests/test_neighbours.py tests/test_conservation.py \
    tests/test_multimaterial.py tests/test_bodies.py 2>&1 | tail -n 6
  step "bench: the tree"; bench bench_tree $sizes
  step "bench: the baseline"; in_tree base bench bench_base $sizes
  step "bench: the tree, IEEE maths"; bench bench_tree_ieee $sizes --fast-math none
  for name in precompute grid fastmath split; do step "bench: $name"; in_tree $name bench bench_$name $sizes; done
  step "bench: the tree, fast kinematics too"; bench bench_tree_fastkin $sizes --fast-math momentum kinematics
  step "bench: the tree, 128 threads a block"; bench bench_tree_block128 $sizes --block-dim 128
  ;;
accuracy)
  step "151 bar: the tree"; bar151 bar151_tree python3 -m warpsph
  step "151 bar: the baseline"; in_tree base bar151 bar151_base python3 -m warpsph
  step "151 bar: fast kinematics"
  bar151 bar151_fastkin python3 -c "import sys, warp as wp, warpsph.kernels.kinematics as k
wp.set_module_options({'fast_math': True}, module=k)
from warpsph.cli import main; sys.exit(main(sys.argv[1:]))"
  step "mesh study: the tree"
  rm -rf /tmp/study && timeout "${STUDY_TIMEOUT:-300}" python3 -m warpsph study mesh --device cuda:0 --jobs 4 \
    --out /tmp/study 2>&1 | grep -v "^  \[" | tail -n 5
  tar -C /tmp -czf "$res/mesh_study_tree.tar.gz" --exclude='*.vtu' --exclude='*.pvd' study
  ;;
large)
  step "99.6M bar: the tree"; BENCH_TIMEOUT=240 bench bench_tree_100M --particles-total 99618816 --steps 4 --repeats 2
  step "256^3 specimen: the tree"; bench bench_tree_specimen256 --specimen-voxels 256 --steps 10 --repeats 2
  step "256^3 specimen: the baseline"; in_tree base bench bench_base_specimen256 --specimen-voxels 256 --steps 10 --repeats 2
  ;;
esac
step "done"
