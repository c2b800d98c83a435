#!/usr/bin/env bash
# Nsight Compute on the three neighbour passes of the 8.34M bar (kinematics, damage, momentum; their
# table walks), one launch of each after the warm-up: issue-slot use, achieved occupancy, the
# stall reasons, and the L1/L2 hit rates of the neighbour gathers. Writes $OUT/profile.csv (ncu's
# raw page, one row a kernel) and prints it; docs/benchmarks.md summarises it. Warp must be
# importable and the package installed.
#   SIZE=8342103   the bar's particle count
set -uo pipefail
out=${OUT:-gpu-out}; mkdir -p "$out"
size=${SIZE:-8342103}
metrics=gpu__time_duration.sum,launch__registers_per_thread,launch__occupancy_limit_registers,\
sm__warps_active.avg.pct_of_peak_sustained_active,sm__inst_issued.avg.pct_of_peak_sustained_active,\
sm__throughput.avg.pct_of_peak_sustained_elapsed,dram__throughput.avg.pct_of_peak_sustained_elapsed,\
l1tex__t_sector_hit_rate.pct,lts__t_sector_hit_rate.pct,smsp__inst_executed.sum,\
smsp__average_warps_issue_stalled_long_scoreboard_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_lg_throttle_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_mio_throttle_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_short_scoreboard_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_wait_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_math_pipe_throttle_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_not_selected_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_selected_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_no_instruction_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_branch_resolving_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_dispatch_stall_per_issue_active.ratio,\
smsp__average_warps_issue_stalled_tex_throttle_per_issue_active.ratio
# the bench's warm-up runs every pass first; skip past it, then one launch of each pass
timeout 560 ncu --target-processes all --kernel-name regex:'deformation_kernel|damage_kernel|variational_kernel' \
  --launch-skip 9 --launch-count 3 --csv --page raw --metrics "$metrics" \
  python3 -m warpsph bench --device cuda:0 --particles-total "$size" --steps 1 --repeats 1 > "$out/profile.csv" \
  2> "$out/profile.log"
echo "ncu exit $?"
grep -v '^==PROF==' "$out/profile.csv" | head -n 8
tail -n 5 "$out/profile.log"
