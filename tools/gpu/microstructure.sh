#!/usr/bin/env bash
# The pore-scale specimens on one GPU, one part per job: PART=claim (the paper's
# claim in 3D: one grain microstructure at 24^3, 36^3, 48^3 voxels at fixed h and at fixed h/dx),
# PART=spheres (a rigid and an elastic-quartz sphere at a = 8 and 16 voxels under the exact far
# field, relaxed; damage onset at a rigid sphere of 8), PART=cox128 (a 128^3 synthetic COx
# specimen pulled to failure, resumable), PART=bench (warpsph bench on 128^3 and 256^3 specimens).
# Results in $OUT/results.tar (run.json, response.csv, the last frame's damage as .npz); console
# in $OUT/job.log.
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${OUT:-gpu-out}; mkdir -p "$out/results" && out=$(realpath "$out")
res=$out/results
exec > >(tee "$out/job.log") 2>&1
pack() { tar -C "$out" -cf "$out/results.tar" results; echo "== $(date +%T) $*"; }
keep() {  # name dir: run.json, response.csv, relaxation.csv and the final frame's fields as .npz
  local name=$1 dir=$2
  for f in run.json response.csv relaxation.csv energy.csv; do cp "$dir/$f" "$res/${name}_$f" 2>/dev/null; done
  python3 - "$dir" "$res/${name}_final.npz" <<'PY'
import re, sys, numpy as np, meshio
from pathlib import Path
d = Path(sys.argv[1]); pvd = (d / "specimen.pvd").read_text()
mesh = meshio.read(d / re.findall(r'file="([^"]+)"', pvd)[-1]); p = mesh.point_data
keep = {k: p[k] for k in ("damage", "material_id", "reference_position", "body_id") if k in p}
keep["stress_xx"] = p["stress"][:, 0]
np.savez_compressed(sys.argv[2], **{k: np.asarray(v, np.float32 if v.dtype.kind == "f" else v.dtype) for k, v in keep.items()})
PY
}
spec() {  # name timeout flags...
  local name=$1 limit=$2; shift 2; rm -rf "/tmp/$name"
  timeout "$limit" python3 -m warpsph scenario specimen --device cuda:0 --quiet --out "/tmp/$name" "$@"
  echo "$name exit $?"; keep "$name" "/tmp/$name"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
GRAINS="--generate grains --edge 9.6e-5 --grain-radius-min 8e-6 --grain-radius-max 2e-5 --grain-gap 6.9282e-6 --seed 1
  --end-strain 8e-4 --frames 4"
case "${PART:-claim}" in
claim)
  for case in "24 4e-6 2.5" "36 2.6666666666666667e-6 3.75" "48 2e-6 5"; do
    set -- $case
    pack "claim: $1^3 at fixed h (support 10 um = $3 voxels)"
    spec "claim_h_$1" 200 $GRAINS --voxel-size "$2" --support-voxels "$3"
    pack "claim: $1^3 at fixed h/dx (support 2.5 voxels)"
    spec "claim_r_$1" 200 $GRAINS --voxel-size "$2" --support-voxels 2.5
  done ;;
spheres)
  RIGID="--generate inclusion --inclusion-kind rigid --inclusion-density 2650 --boundary exact --frames 1"
  QUARTZ="--generate inclusion --inclusion-youngs-modulus 94.5e9 --inclusion-poisson-ratio 0.074 --inclusion-density 2650
    --boundary exact --frames 1"
  for a in 8 16; do
    e=$((5 * a)); pack "spheres: a = $a, edge $e"
    spec "rigid_a$a" 150 $RIGID --radius-voxels $a --edge-voxels $e --relax --hold-transits 20
    spec "quartz_a$a" 150 $QUARTZ --radius-voxels $a --edge-voxels $e --relax --hold-transits 20
  done
  pack "onset at a rigid sphere of 8"
  spec onset_rigid_a8 200 $RIGID --radius-voxels 8 --edge-voxels 40 --remote-stress 1.4e6 --ramp-transits 10 \
    --hold-transits 5 ;;
cox128)
  dir=/tmp/cox128
  if [ -f "$dir/checkpoint.npz" ] && [ "${RESUME:-0}" = 1 ]; then
    timeout 500 python3 -m warpsph resume "$dir" --quiet; echo "cox128 resume exit $?"
  else
    rm -rf "$dir"
    timeout 500 python3 -m warpsph scenario specimen --device cuda:0 --quiet --out "$dir" --generate grains \
      --edge-voxels 128 --voxel-size 1e-6 --seed 7 --end-strain 6e-4 --frames 6 --checkpoint-every 1500
    echo "cox128 exit $?"
  fi
  keep cox128 "$dir" ;;
bench)
  timeout 400 python3 -m warpsph bench --device cuda:0 --specimen-voxels 128 256 --json "$res/bench_specimens.json"
  echo "bench exit $?" ;;
final)  # the 256^3 step timed, then a 128^3 specimen pulled to failure faster
  pack "bench 256^3"
  timeout 150 python3 -m warpsph bench --device cuda:0 --specimen-voxels 256 --json "$res/bench_specimens.json"
  echo "bench exit $?"
  pack "cox128, 5e-4 over 8 transits"
  spec cox128 300 --generate grains --edge-voxels 128 --voxel-size 1e-6 --seed 7 --end-strain 5e-4 \
    --strain-rate 800 --ramp-transits 1 --frames 4 ;;
esac
pack "done"
