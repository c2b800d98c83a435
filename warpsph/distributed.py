"""One problem on several ranks (issue 17, first part): each rank runs its block of the body with
its ghosts appended (warpsph.decomposition), the solver exchanging the ghosts after each pass
(warpsph.halo); the kernels are those of a single domain.

Every rank builds the whole problem (the same on each) and cuts it the same way. This part keeps
the decomposition of the start for the whole run: the halo must cover every particle that comes
within the support of a rank's own during the run, which :func:`run_decomposed` checks every
step (no particle may have moved more than half the halo's margin beyond the support); the
particles' migration between ranks is the next part. Served: updated-Lagrangian runs without
rigid bodies and without dynamic relaxation's stopping rule.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from warpsph.decomposition import RankLayout, decompose
from warpsph.halo import HaloExchange
from warpsph.model import Model
from warpsph.neighbours import TABLE_SKIN
from warpsph.params import ParameterError, plan_steps
from warpsph.solver import Solver


def subset_problem(problem, local: np.ndarray):
    """The problem restricted to the particles ``local`` (global indices, in their local order):
    groups renumbered to the local slots, the global run's speed limit kept."""
    index = np.full(problem.particle_count, -1, np.int64)
    index[local] = np.arange(local.size)
    groups = {name: index[np.asarray(members)][index[np.asarray(members)] >= 0]
              for name, members in problem.groups.items()}
    return dataclasses.replace(problem, positions=problem.positions[local], volumes=problem.volumes[local],
                               material_id=np.asarray(problem.material_id)[local], groups=groups,
                               speed_limit=problem.resolved_speed_limit, context=None,
                               body_id=None if problem.body_id is None else np.asarray(problem.body_id)[local])


@dataclass
class RankRun:
    """What a rank holds at the end of a decomposed run."""

    layout: RankLayout
    model: Model
    state: object
    fields: object
    steps: int
    dt: float
    exchange: HaloExchange


def check_decomposable(problem) -> None:
    """ParameterError for what a decomposed run does not serve yet (module docstring)."""
    if problem.numerics.formulation != "ulsph":
        raise ParameterError("formulation", problem.numerics.formulation, "ulsph in a decomposed run")
    if problem.body_id is not None and np.any(np.asarray(problem.body_id) >= 0):
        raise ParameterError("phases", "rigid bodies", "a body without rigid phases in a decomposed run")
    if problem.relaxation is not None:
        raise ParameterError("relax", "on", "off in a decomposed run")


def run_decomposed(problem, comm, device="cpu", halo: float | None = None, on_step=None) -> RankRun:
    """Run the problem on comm's ranks (each calls this); ``halo`` [m]: the ghosts' width (default
    the support plus the table's skin). ``on_step(step, state, fields, run)`` after each step."""
    check_decomposable(problem)
    support = problem.numerics.support_radius
    halo = support * (1.0 + TABLE_SKIN) if halo is None else float(halo)
    if halo <= support:
        raise ParameterError("halo", halo, f"a width beyond the support ({support:.6g} m)")
    layout = decompose(problem.positions, comm.Get_size(), halo)[comm.Get_rank()]
    model = Model.from_problem(subset_problem(problem, layout.local), device)
    solver = Solver(model)
    exchange = solver.halo = HaloExchange(comm, layout)
    # one domain refills its table when any particle has moved half the skin: so do all ranks at once,
    # which keeps each neighbourhood's order, and the sums, those of one domain
    solver.search.agree = lambda stale: comm.allreduce(stale, op=_max_op())
    state, spare = model.state(), model.state()
    solver.initialise(state)
    steps, dt = plan_steps(problem.end_time, problem.time_step_cfl)
    run = RankRun(layout, model, state, solver.fields, steps, dt, exchange)
    margin = 0.5 * (halo - support)
    owned = layout.owned_slots
    for step in range(steps):
        solver.step(state, spare, dt)
        state, spare = spare, state
        run.state = state
        moved = float(np.sqrt((state.displacements.numpy()[owned] ** 2).sum(axis=1)).max()) if owned.size else 0.0
        if comm.allreduce(moved, op=_max_op()) > margin:
            raise ParameterError("halo", halo, f"a halo wider than the support by twice the largest displacement "
                                 f"(a particle moved {moved:.4g} m by step {step + 1}; migration is not served yet)")
        if step % 50 == 49:
            solver.check(state, step + 1, problem.resolved_speed_limit)
        if on_step is not None:
            on_step(step + 1, state, solver.fields, run)
    return run


def _max_op():
    from mpi4py import MPI

    return MPI.MAX
