"""The tables of docs/calibration.md, from the committed results of docs/results/issue18/:
``python -m warpsph.calibration.report_calibration [RESULTS_DIR]`` prints them, and a test checks that the
document holds exactly these (tests/test_calibrate.py), so that its numbers cannot drift."""

from __future__ import annotations

import json
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "issue18"


def twin_table(results: Path = RESULTS) -> str:
    """One row per twin_bar*_<device>/calibration.json: start, fitted, errors, iterations, wall time."""
    rows = ["| bar | device | start (εt0, εtu) | fitted (εt0, εtu) | error vs (0.022, 0.060) | iterations "
            "(evaluations) | misfit start → fitted | one gradient / its forward pass | wall | commit |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for path in sorted(results.glob("twin_bar*/calibration.json"), key=lambda p: int(p.parent.name[8:].split("_")[0])):
        record = json.loads(path.read_text())
        start, fitted = list(record["start"].values()), list(record["fitted"].values())
        errors = [abs(f / t - 1.0) for f, t in zip(fitted, (0.022, 0.060))]
        cost = record["gradient_cost"]
        bar, device = path.parent.name[len("twin_bar"):].split("_", 1)
        rows.append(f"| {bar} | {device} | {start[0]:.3f}, {start[1]:.3f} | {fitted[0]:.6f}, {fitted[1]:.6f} | "
                    f"{errors[0]:.1e}, {errors[1]:.1e} | {record['iterations']} ({record['evaluations']}) | "
                    f"{record['misfit_start']:.2e} → {record['misfit_fitted']:.1e} | "
                    f"{cost['gradient_s']:.2f} s / {cost['forward_s']:.2f} s | {record['wall_time_s']:.0f} s | "
                    f"{record['source_commit'][:7]}{'+dirty' if record['source_commit'].endswith('+dirty') else ''} |")
    return "\n".join(rows)


def cost_table(results: Path = RESULTS) -> str:
    """One row per adjoint_cost_*.json (tools/adjoint_cost.py)."""
    rows = ["| case | particles | steps | checkpoints | bytes per checkpoint (per particle) | held | peak growth "
            "| forward | gradient | gradient / forward | commit |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for path in sorted(results.glob("adjoint_cost_*.json")):
        r = json.loads(path.read_text())
        per_particle = r["bytes_per_checkpoint"] / r["particles"]
        rows.append(f"| {r['case'].split(',')[0]} ({r['device']}) | {r['particles']} | {r['steps']} | "
                    f"{r['checkpoints']} | {r['bytes_per_checkpoint'] / 2**20:.2f} MiB ({per_particle:.0f} B) | "
                    f"{r['peak_bytes_held_by_the_run'] / 2**20:.0f} MiB | "
                    f"{r['peak_memory_growth_bytes'] / 2**20:.0f} MiB | "
                    f"{r['forward_s']:.2f} s | {r['gradient_s']:.2f} s | {r['gradient_over_forward']:.2f} | "
                    f"{r['commit']} |")
    return "\n".join(rows)


if __name__ == "__main__":
    where = Path(sys.argv[1]) if len(sys.argv) > 1 else RESULTS
    print(twin_table(where) + "\n\n" + cost_table(where))
