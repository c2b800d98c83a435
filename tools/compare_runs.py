"""Compare two runs of the default bar (profile.csv, run.json), or two mesh studies
(summary.csv): what docs/benchmarks.md reports as the accuracy before and after a change.

    python tools/compare_runs.py profiles A/profile.csv B/profile.csv
    python tools/compare_runs.py studies A/summary.csv B/summary.csv

profiles: per column, the largest |a - b| over the column's largest |a| (the x column skipped).
studies: per case, both widths at the end and at D_c = 0.28 and the exact-solution errors, the
relative change of each width, and the largest |change| of each width column.
"""
import csv
import sys

import numpy as np

WIDTHS = ("width_half_peak", "width_above_1e-3", "width_half_peak_at_0.28", "width_above_1e-3_at_0.28")
ERRORS = ("inner_velocity_error", "inner_stress_error", "outer_stress_error")


def read(path: str) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def profiles(a: str, b: str) -> None:
    rows_a, rows_b = read(a), read(b)
    for column in rows_a[0]:
        if column == "x":
            continue
        x = np.array([float(r[column]) for r in rows_a])
        y = np.array([float(r[column]) for r in rows_b])
        scale = np.abs(x).max() or 1.0
        print(f"{column:>12}: {np.abs(x - y).max() / scale:.2g}")


def studies(a: str, b: str) -> None:
    before = {r["case"]: r for r in read(a)}
    after = {r["case"]: r for r in read(b)}
    worst = dict.fromkeys(WIDTHS, 0.0)
    print("| case | " + " | ".join(f"{w} [mm] before / after" for w in WIDTHS) + " | "
          + " | ".join(f"{e} before / after" for e in ERRORS) + " |")
    print("|---" * (1 + len(WIDTHS) + len(ERRORS)) + "|")
    for case, row in before.items():
        cells = []
        for w in WIDTHS:
            x, y = float(row[w]), float(after[case][w])
            worst[w] = max(worst[w], abs(y - x) / x)
            cells.append(f"{1e3 * x:.3f} / {1e3 * y:.3f}")
        cells += [f"{float(row[e]):.3g} / {float(after[case][e]):.3g}" for e in ERRORS]
        print(f"| {case} | " + " | ".join(cells) + " |")
    print("largest relative change: " + ", ".join(f"{w} {100 * v:.3f}%" for w, v in worst.items()))


if __name__ == "__main__":
    {"profiles": profiles, "studies": studies}[sys.argv[1]](*sys.argv[2:4])
