"""docs/benchmarks.md's tables of decomposed runs, from the files tools/decomposed_bench.py
writes under docs/results/issue17/: per rank count, the step and the halo's share of it, and each
rank's ghosts and bytes against the cost model of docs/theory_parallel.md, "The halo's cost model"."""

from __future__ import annotations

import json
from pathlib import Path

from warpsph.io.markdown import table as _table


def decomposition_markdown(results: Path) -> list[str]:
    """The section's lines ([] where no file stands)."""
    files = sorted(Path(results).glob("issue17/decomposed_*.json"))
    if not files:
        return []
    runs = [(path.name, json.loads(path.read_text())) for path in files]
    lines = ["## One run over several ranks", "",
             "Written by `tools/decomposed_bench.py` (`mpiexec -n P python -m mpi4py tools/decomposed_bench.py "
             "--edge-voxels E`): a `specimen --generate box` cube cut by recursive bisection, each repeat S steps "
             "timed with the devices synchronised; the halo's time is the exchange rounds' own, each synchronised "
             "before and after, so it includes the wait for the slowest rank. Efficiency: the one-rank step over P "
             "times the P-rank step, where the file of one rank on the same device and body is there. Model "
             "ghosts: the cost model's (docs/theory_parallel.md) count prod(s_a + m_a w) - prod(s_a) for the rank's "
             "block (w the halo in "
             "spacings), and on the lattice, with the floor(w) planes strictly within w. Where the ranks outnumber "
             "the host's cores (a CPU file), they take turns on the cores: the step then measures the sharing, and the "
             "halo's time the wait for the ranks descheduled.", ""]
    single = {(doc["device_name"], doc["particles"]): doc for _, doc in runs if doc["ranks"] == 1}
    header = ["file", "device", "commit", "particles", "ranks", "transport", "ms/step", "halo ms/step", "halo share",
              "efficiency"]
    rows = []
    for name, doc in runs:
        step = max(rank["ms_per_step"] for rank in doc["rank_table"])
        halo = max(rank["halo_ms_per_step"] for rank in doc["rank_table"])
        one = single.get((doc["device_name"], doc["particles"]))
        efficiency = f"{one['rank_table'][0]['ms_per_step'] / (doc['ranks'] * step):.0%}" if one else ""
        host = f"{doc['host_cpu']}, {doc['host_cores']} cores"
        rows.append([f"`{name}`", f"{doc['device_name']} ({host})", str(doc["source_commit"])[:7],
                     f"{doc['particles']:,}", str(doc["ranks"]), doc["transport"], f"{step:.2f}", f"{halo:.2f}",
                     f"{halo / step:.1%}", efficiency])
    lines += _table(header, rows) + [""]
    header = ["file", "rank", "own", "ghosts", "model ghosts", "lattice model", "bytes sent per step",
              "model bytes (ghosts sent x B per ghost)"]
    rows = []
    for name, doc in runs:
        if doc["ranks"] == 1:
            continue
        for rank in doc["rank_table"]:
            rows.append([f"`{name}`", str(rank["rank"]), f"{rank['own']:,}", f"{rank['ghosts']:,}",
                         f"{rank['model_ghosts']:,.0f}", f"{rank['model_ghosts_lattice']:,.0f}",
                         f"{rank['bytes_sent_per_step']:,.0f}",
                         f"{rank['model_bytes_per_step']:,} ({doc['bytes_per_ghost_per_step']} B)"])
    return lines + _table(header, rows) + [""]
