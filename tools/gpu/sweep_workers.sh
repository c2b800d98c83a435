#!/usr/bin/env bash
# The h study as a sweep (docs/examples/sweeps/h_cuda.toml) on one GPU
# with K = 1, 2, 3, 4 workers per GPU, the wall time of each. Dask travels as wheels in .whl/
# (installed by the call's command). One small bar first fills Warp's kernel cache, so that no
# sweep pays the compilation and the four walls compare. Results in $OUT/results_sweep.tar
# (sweep.csv and the sweep's console for each K, walls.csv), console in $OUT/sweep.log.
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out/sweep" && out=$(realpath "$out")
res=$out/sweep
exec > >(tee "$out/sweep.log") 2>&1
pack() { tar -C "$out" -cf "$out/results_sweep.tar" sweep; echo "== $(date +%T) $*"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
pack "warm the kernel cache"
timeout 120 python3 -m warpsph scenario bar --particles 201 --device cuda:0 --frames 1 --quiet \
  --out /tmp/warm --overwrite > /dev/null; echo "warm-up exit $?"
echo "workers_per_gpu,wall_s,exit_code" > "$res/walls.csv"
start=$SECONDS
for k in ${KS:-1 2 3 4}; do
  if [ $((SECONDS - start)) -gt "${DEADLINE:-420}" ]; then echo "not started: K=$k"; continue; fi
  pack "h sweep, $k worker(s) per GPU"
  rm -rf "/tmp/h_k$k"; t0=$(date +%s.%N)
  timeout 300 python3 -m warpsph sweep docs/examples/sweeps/h_cuda.toml --out "/tmp/h_k$k" \
    --workers-per-gpu "$k" > "$res/sweep_k$k.log" 2>&1
  rc=$?; t1=$(date +%s.%N)
  echo "$k,$(python3 -c "print(round($t1 - $t0, 2))"),$rc" | tee -a "$res/walls.csv"
  cp "/tmp/h_k$k/sweep.csv" "$res/sweep_k$k.csv" 2>/dev/null; tail -n 3 "$res/sweep_k$k.log"
done
pack "done"
