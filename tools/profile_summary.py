"""The summary table of an Nsight Compute raw CSV of the three neighbour passes
(tools/gpu/profile.sh): per kernel its time, registers, occupancy, issue-slot use, the L1 and L2
hit rates of its gathers and its three largest stall reasons (warps stalled per issue).

    python tools/profile_summary.py docs/results/profile_h200_1530967/ncu_raw.csv
"""
import csv
import sys

PASS = {"deformation_kernel": "kinematics", "damage_kernel": "damage", "variational_kernel": "momentum"}
STALL = "smsp__average_warps_issue_stalled_"


def rows(path: str) -> list[dict]:
    lines = [line for line in open(path, encoding="utf-8") if line.startswith('"')]
    table = list(csv.reader(lines))
    header = table[0]
    return [dict(zip(header, row)) for row in table[2:]]  # the second row holds the units


def number(text: str) -> float:
    return float(text.replace(",", ""))


def summary(path: str) -> str:
    out = ["| pass | time [ms] | registers | warps active / possible [%] | issue slots used [%] | L1 hit [%] "
           "| L2 hit [%] | DRAM [% of peak] | largest stalls (warps per issue) |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in rows(path):
        name = next(label for key, label in PASS.items() if row["Kernel Name"].startswith(key))
        stalls = sorted(((number(v), k[len(STALL):].replace("_per_issue_active.ratio", ""))
                         for k, v in row.items() if k.startswith(STALL)), reverse=True)[:3]
        out.append(f"| {name} | {number(row['gpu__time_duration.sum']) / 1e6:.2f} | "
                   f"{row['launch__registers_per_thread']} | "
                   f"{number(row['sm__warps_active.avg.pct_of_peak_sustained_active']):.1f} / "
                   f"{number(row['sm__maximum_warps_per_active_cycle_pct']):.1f} | "
                   f"{number(row['sm__inst_issued.avg.pct_of_peak_sustained_active']):.1f} | "
                   f"{number(row['l1tex__t_sector_hit_rate.pct']):.1f} | "
                   f"{number(row['lts__t_sector_hit_rate.pct']):.1f} | "
                   f"{number(row['dram__throughput.avg.pct_of_peak_sustained_elapsed']):.1f} | "
                   + ", ".join(f"{name} {value:.2f}" for value, name in stalls) + " |")
    return "\n".join(out)


if __name__ == "__main__":
    print(summary(sys.argv[1]))
