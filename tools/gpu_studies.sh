#!/usr/bin/env bash
# `warpsph study all` (the paper's sizes) on cuda:0; packs everything but the VTU frames into
# $OUT/studies.tar.gz for `warpsph report` on any machine.
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}
mkdir -p "$out"
python3 -m warpsph study all --device cuda:0 --out /tmp/study 2>&1 | tail -n 60 | tee "$out/studies_log.txt"
tar -C /tmp -czf "$out/studies.tar.gz" --exclude='*.vtu' --exclude='*.pvd' study
ls -la "$out"
