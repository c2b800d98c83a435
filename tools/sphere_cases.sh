#!/usr/bin/env bash
# The bonded rigid sphere and the elastic quartz sphere at a = 4 and 8 voxels in the 5 GPa clay,
# held at the exact far field and relaxed (docs/validation.md, "Rigid sphere in an elastic matrix"):
# each case's run.json and relaxation.csv under DIR (default sphere_cases/), on the CPU by default.
#     tools/sphere_cases.sh DIR [DEVICE]
set -euo pipefail
out=${1:-sphere_cases}; device=${2:-cpu}
mkdir -p "$out"
common=(--generate inclusion --boundary exact --relax --hold-transits 40 --frames 1 --quiet --device "$device"
        --matrix-youngs-modulus 5e9 --matrix-poisson-ratio 0.3 --inclusion-density 2650)
rigid=(--inclusion-kind rigid)
quartz=(--inclusion-youngs-modulus 94.5e9 --inclusion-poisson-ratio 0.074)
for a in 4 8; do
  for kind in rigid quartz; do
    name=${kind}_a$a; declare -n extra=$kind
    python3 -m warpsph scenario specimen "${common[@]}" "${extra[@]}" --radius-voxels $a --edge-voxels $((5 * a)) \
      --out "$out/run_$name" --overwrite
    cp "$out/run_$name/run.json" "$out/${name}_run.json"; cp "$out/run_$name/relaxation.csv" "$out/${name}_relaxation.csv"
    python3 - "$out/${name}_run.json" <<'PY'
import json, sys
record = json.load(open(sys.argv[1]))
peak, relax = record["verification"]["pole_peak"], record["relaxation"]
print(f"{sys.argv[1]}: pole {peak['sph']:.3f} (smoothed exact {peak['exact_smoothed']:.3f}), "
      f"rest at step {relax.get('converged_at_step')}, {record['loop_wall_time_s']:.0f} s")
PY
  done
done
