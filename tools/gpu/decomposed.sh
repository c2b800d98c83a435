#!/usr/bin/env bash
# A decomposed run on one GPU, in two parts on one machine (docs/benchmarks.md, "One run over several
# ranks"). Warp must be importable; results go under $OUT.
#   PART=nccl  with nccl4py importable: NCCL's path from Warp arrays and
#              back (tools/nccl_smoke.py), and one-domain CUDA references of the decomposed cases
#   PART=mpi   with mpich and mpi4py importable: the same cases on 2 ranks sharing the card
#              (MPI transport through the host) against them, and tools/decomposed_bench.py on 1
#              and 2 ranks for each edge of EDGES (default 100 200)
#   PART=all   both, in one job
#   PART=scaling  on a machine of several GPUs (after PART=all's installs, same warm machine):
#              weak scaling (EDGE^3 particles a GPU, default 200: 8M) and strong scaling (a STRONG^3
#              box, default 400: 64M) on 1, 2, 4 and 8 ranks, one GPU a rank, over TRANSPORTS (default
#              "nccl mpi"), and a box of BIG^3 particles (default 585: 200M) on every card
set -uo pipefail
out=${OUT:?}
export NCCL_NVLS_ENABLE=0 TORCH_SYMM_MEM_DISABLE_MULTICAST=1 NVSHMEM_DISABLE_NVLS=1 UCX_TLS=self,sm
ref=/tmp/decomposed-ref
bar=(scenario bar --particles 151 --velocity 100 --device cuda --frames 4 --quiet)
rigid=(scenario specimen --generate inclusion --edge-voxels 24 --inclusion-kind rigid --inclusion-density 2650
       --device cuda --frames 2 --quiet)
nvidia-smi -L > "$out/gpu.txt"
nccl_part() {
  python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/nccl4py-*.whl
  export PYTHONPATH=/tmp/site:$PYTHONPATH
  timeout 120 python3 tools/nccl_smoke.py 1000000 > "$out/nccl_smoke.txt" 2>&1; echo "nccl smoke rc $?" >> "$out/nccl_smoke.txt"
  mkdir -p $ref
  python3 -m warpsph "${bar[@]}" --out $ref/bar 2> "$out/bar_one.err"
  python3 -m warpsph "${rigid[@]}" --out $ref/rigid 2> "$out/rigid_one.err"
  ls $ref/bar $ref/rigid > "$out/ref.txt"
}
mpi_part() {
  python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/mpi4py-*.whl .whl/nccl4py-*.whl
  python3 -m zipfile -e .whl/mpich-*.whl /tmp/mpich
  data=$(echo /tmp/mpich/mpich-*.data/data)
  chmod +x "$data"/bin/*
  export PYTHONPATH=/tmp/site:$PYTHONPATH PATH=$data/bin:$PATH LD_LIBRARY_PATH=$data/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  launch=(timeout 150 mpiexec -hosts localhost -n 2 python3 -m mpi4py)
  for case in bar rigid; do
    [ $case = bar ] && args=("${bar[@]}") || args=("${rigid[@]}")
    "${launch[@]}" -m warpsph "${args[@]}" --out /tmp/$case-2 2> "$out/${case}_two.err"
    for f in $ref/$case/*.csv; do
      cmp -s "$f" /tmp/$case-2/$(basename "$f") && echo "$case $(basename "$f") identical" || echo "$case $(basename "$f") DIFFERS"
    done >> "$out/compare.txt"
  done
  for edge in ${EDGES:-100 200}; do
    timeout 150 python3 -m mpi4py tools/decomposed_bench.py --device cuda --edge-voxels $edge --json "$out/bench_1rank_$edge.json" > /dev/null 2> "$out/bench_1rank_$edge.err"
    "${launch[@]}" tools/decomposed_bench.py --device cuda --edge-voxels $edge --json "$out/bench_2ranks_$edge.json" > /dev/null 2> "$out/bench_2ranks_$edge.err"
  done
}
scaling_part() {
  data=$(echo /tmp/mpich/mpich-*.data/data)
  export PYTHONPATH=/tmp/site:$PYTHONPATH PATH=$data/bin:$PATH LD_LIBRARY_PATH=$data/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  cards=$(nvidia-smi -L | wc -l)
  for transport in ${TRANSPORTS:-nccl mpi}; do
    for ranks in 1 2 4 8; do
      [ "$ranks" -gt "$cards" ] && continue
      for run in "weak --weak --edge-voxels ${EDGE:-200}" "strong --edge-voxels ${STRONG:-400}"; do
        set -- $run
        name=$1; shift
        WARPSPH_HALO_TRANSPORT=$transport timeout 500 mpiexec -hosts localhost -n $ranks python3 -m mpi4py \
          tools/decomposed_bench.py --device cuda "$@" --json "$out/decomposed_${name}_${ranks}gpu_$transport.json" \
          > /dev/null 2> "$out/decomposed_${name}_${ranks}gpu_$transport.err"
      done
    done
  done
  WARPSPH_HALO_TRANSPORT=nccl timeout 550 mpiexec -hosts localhost -n "$cards" python3 -m mpi4py tools/decomposed_bench.py \
    --device cuda --edge-voxels ${BIG:-585} --steps 5 --repeats 1 --json "$out/decomposed_big_${cards}gpu_nccl.json" \
    > /dev/null 2> "$out/decomposed_big_${cards}gpu_nccl.err"
}
case "${PART:?}" in
nccl) nccl_part ;;
mpi) mpi_part ;;
all) nccl_part; mpi_part ;;
scaling) scaling_part ;;
esac
ls "$out"
