"""The per-change table of docs/benchmarks.md for the pair-loop diet: for each change,
the static sm_90 counts per pair of the three passes (tools/kernel_sass.py JSON) beside the
measured ms per pass and per step at 8.34M particles and the 24k bar's step (warpsph bench
JSON), with the speed-up over the first row.

    python tools/diet_table.py RESULTS_DIR NAME:SASS_JSON:BENCH_JSON:LABEL ...
"""
import json
import sys
from pathlib import Path

PASSES = (("momentum", "momentum.compute_acceleration"), ("kinematics", "kinematics.compute_deformation"),
          ("damage", "damage.update_damage_and_stress"))


def rows(results: Path, specs: list[str]) -> list[str]:
    header = ("| change | registers m / k / d | instructions a pair m / k / d | loads a pair m / k / d "
              "| momentum [ms] | kinematics [ms] | damage [ms] | neighbours [ms] | step at 8.34M [ms] "
              "| particle-steps/s | x | 24k step [ms] |")
    out = [header, "|" + "---|" * (header.count("|") - 1)]
    first = None
    for spec in specs:
        name, sass_file, bench_file, label = spec.split(":", 3)
        sass = json.loads((results / sass_file).read_text())
        bench = json.loads((results / bench_file).read_text())
        big = max(bench["rows"], key=lambda r: r["particles"])
        small = min(bench["rows"], key=lambda r: r["particles"])
        phase = big["phase_time_per_step_s"]
        step = big["time_per_step_s"]
        first = first or step
        counts = [sass[key] for _, key in PASSES]
        out.append(f"| {label} | " + " / ".join(str(c["registers"]) for c in counts) + " | "
                   + " / ".join(str(c["instructions"]) for c in counts) + " | "
                   + " / ".join(str(c["ldg"]) for c in counts) + " | "
                   + " | ".join(f"{phase[p] * 1e3:.2f}" for p, _ in PASSES) + f" | {phase['neighbours'] * 1e3:.2f} | "
                   + f"{step * 1e3:.2f} | {big['particles'] / step:.3g} | {first / step:.2f} | "
                   + f"{small['time_per_step_s'] * 1e3:.3f} |")
    return out


if __name__ == "__main__":
    print("\n".join(rows(Path(sys.argv[1]), sys.argv[2:])))
