#!/usr/bin/env bash
# The paper-size studies on cuda:0 (ablation first, then mesh, models, h, table1 and the TLSPH
# mesh study), packing everything but the VTU frames into $OUT/studies.tar.gz for
# `warpsph report` on any machine. A call that runs out of time (BUDGET seconds, default 540)
# still packs what finished; run it again on the same warm machine and the finished cases are
# reused. JOBS cases share the GPU at a time (default 4: the paper's bars are small for a GPU).
# Set WARPSPH_SOURCE_COMMIT to the commit the tree was sent from (run.json records it).
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}
root=${STUDIES:-/tmp/study}
jobs=${JOBS:-4}
budget=${BUDGET:-540}
mkdir -p "$out" "$root"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$out/gpu.txt"
# compile the kernels once, before several processes would each compile them
python3 -m warpsph scenario bar --particles 41 --layers 3 --frames 1 --device cuda:0 --quiet --overwrite \
  --out /tmp/warm --smooth-stress > /dev/null
run_all() {
  for study in ablation mesh models h table1; do
    python3 -m warpsph study "$study" --device cuda:0 --jobs "$jobs" --out "$root" || return 1
  done
  python3 -m warpsph study mesh --formulation tlsph --device cuda:0 --jobs "$jobs" --out "$root"
}
export -f run_all
export root jobs
timeout "$budget" bash -c run_all 2>&1 | grep -v "^  \[" | tail -n 40 | tee "$out/studies_log.txt"
echo "exit: ${PIPESTATUS[0]}" | tee -a "$out/studies_log.txt"
tar -C "$(dirname "$root")" -czf "$out/studies.tar.gz" --exclude='*.vtu' --exclude='*.pvd' \
  "$(basename "$root")"
ls -la "$out"
