#!/usr/bin/env bash
# The calibration on one GPU: the twin experiment on the 151 bar (151 x 9 x 9) on cuda:0, and the
# cost of one gradient (tools/adjoint_cost.py) for the 151 bar and a 48^3 specimen. Run from the
# repository root with warp importable (and scipy, which the GPU image has). Results in
# $OUT/results18.tar (calibration.json/.csv/.png, the cost JSONs), console in $OUT/job18.log.
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out/results18" && out=$(realpath "$out")
res=$out/results18
exec > >(tee "$out/job18.log") 2>&1
pack() { tar -C "$out" -cf "$out/results18.tar" results18; echo "== $(date +%T) $*"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
work=/tmp/twin151; rm -rf "$work"; mkdir -p "$work"
pack "target: the 151 bar with eps_t0 = 0.022, eps_tu = 0.060"
timeout 200 python3 -m warpsph scenario bar --particles 151 --velocity 100 --frames 1 --device cuda:0 --quiet \
  --out "$work/target"; echo "target exit $?"
sed -e 's/^particles = 101/particles = 151/' -e '/^layers = 3/d' -e 's/^device = "cpu"/device = "cuda:0"/' \
  docs/examples/calibrate/twin_bar.toml > "$work/twin151.toml"
pack "calibrate the 151 bar"
t0=$(date +%s.%N)
timeout "${CALIBRATE_TIMEOUT:-300}" python3 -m warpsph calibrate "$work/twin151.toml" --out "$work/cal" 2>&1 | tail -n 25
echo "calibrate wall $(python3 -c "print(round($(date +%s.%N) - $t0, 1))") s"
cp "$work/cal/calibration.json" "$work/cal/calibration.csv" "$work/cal/calibration.png" "$res/" 2>/dev/null
pack "gradient cost: 151 bar"
timeout 200 python3 tools/adjoint_cost.py bar151 --device cuda:0 --json "$res/adjoint_cost_bar151_cuda.json" | tail -n 12
pack "gradient cost: 48^3 specimen"
timeout 150 python3 tools/adjoint_cost.py specimen --edge-voxels 48 --device cuda:0 \
  --json "$res/adjoint_cost_specimen48_cuda.json" | tail -n 12
pack "done"
