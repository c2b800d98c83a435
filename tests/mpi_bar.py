"""A bar decomposed over the ranks of an MPI job (tests/test_mpi.py runs it under mpiexec):

    mpiexec -hosts localhost -n P python -m mpi4py tests/mpi_bar.py OUT_DIR HALO [BAR FLAGS...]

HALO: the ghosts' width [m]. Rank 0 writes OUT_DIR/profile.csv (the end profile of the gathered
particles), OUT_DIR/centre.csv (the centre's means at every step, summed over the ranks) and
OUT_DIR/halo.json (ghosts, rounds, bytes and new cuts of each rank). WARPSPH_MPI_MIGRATE=0
keeps the first cut (the halo must then cover the run's displacements). WARPSPH_MPI_FAIL_AT=STEP:
the last rank raises there, to show that one failing rank ends the job (python -m mpi4py aborts it).
"""

import json
import os
import sys
from pathlib import Path

import numpy as np

from warpsph.io import flags
from warpsph.core import scenario as scenarios
from warpsph.parallel.distributed import run_decomposed
from warpsph.parallel.halo import gather_to_root
from warpsph.io.output import write_csv

BAR = ["--particles", "101", "--layers", "3", "--velocity", "100"]
"""The whole run of the test's bar, to failure at its centre."""
WIDE_HALO = 8e-3
"""Ghost width [m] for BAR with the first cut kept: the support (2.5 mm) plus twice the ends'
largest displacement (2.2 mm) and a margin."""


def main() -> None:
    from mpi4py import MPI  # here, not at import: the tests import this module's constants in-process

    comm = MPI.COMM_WORLD
    me, out, halo_width = comm.Get_rank(), Path(sys.argv[1]), float(sys.argv[2])
    fail_at = int(os.environ["WARPSPH_MPI_FAIL_AT"]) if os.environ.get("WARPSPH_MPI_FAIL_AT") else None
    scenario = scenarios.get("bar")
    problem = scenario.build(flags.parse(scenario.Parameters, sys.argv[3:] or BAR))
    geometry = problem.context
    centre = np.asarray(problem.groups["centre"])
    rows = [np.zeros(3)]  # the state at rest
    picked = {}

    def on_step(step, state, fields, run):
        if fail_at is not None and step == fail_at and me == comm.Get_size() - 1:
            raise RuntimeError(f"rank {me} fails at step {step} (the test's hook)")
        if picked.get("layout") is not run.layout:  # a new cut: the centre's particles have new slots
            picked["layout"] = run.layout
            picked["local"] = run.layout.owned_slots[np.isin(run.layout.owned, centre)]
        k = picked["local"]
        sums = np.array([fields.strain.numpy()[k, 0, 0].astype(np.float64).sum(),
                         fields.stress_pk1.numpy()[k, 0, 0].astype(np.float64).sum(),
                         state.damage.numpy()[k].astype(np.float64).sum()])
        rows.append(comm.allreduce(sums) / centre.size)

    migrate = os.environ.get("WARPSPH_MPI_MIGRATE", "1") == "1"
    run = run_decomposed(problem, comm, "cpu", halo=halo_width, on_step=on_step, migrate=migrate)
    state, fields = run.state, run.fields
    gathered = gather_to_root(comm, run.layout, {
        "damage": state.damage.numpy(), "displacements": state.displacements.numpy(),
        "velocities": state.velocities.numpy(), "strain_xx": fields.strain.numpy()[:, 0, 0],
        "stress_xx": fields.stress_pk1.numpy()[:, 0, 0]}, problem.particle_count)
    halo = comm.gather({"rank": me, "owned": int(run.layout.owned.size), "ghosts": int(run.layout.ghosts.size),
                        "rounds": run.exchange.rounds, "bytes_sent": run.exchange.bytes_sent,
                        "migrations": getattr(run.exchange, "migrations", 0)}, root=0)
    if me == 0:
        out.mkdir(parents=True, exist_ok=True)
        columns = scenario_profile(geometry, gathered)
        write_csv(out / "profile.csv", ["x", "damage", "u_x", "v_x", "strain_xx", "stress_xx"], columns)
        table = np.asarray(rows)
        write_csv(out / "centre.csv", ["t", "strain_xx", "stress_xx", "damage"],
                  [np.arange(table.shape[0]) * run.dt, table[:, 0], table[:, 1], table[:, 2]])
        (out / "halo.json").write_text(json.dumps(halo, indent=1))


def scenario_profile(geometry, gathered):
    from warpsph.scenarios.bar import profile_columns

    return profile_columns(geometry, gathered["damage"], gathered["displacements"], gathered["velocities"],
                           gathered["strain_xx"], gathered["stress_xx"])


if __name__ == "__main__":
    main()
