"""One problem on several ranks: each rank runs its block of the body with
its ghosts appended (warpsph.parallel.decomposition), the solver exchanging the ghosts after each pass
(warpsph.parallel.halo); the kernels are those of a single domain.

Every rank builds the whole problem (the same on each) and cuts it the same way. The cut follows
the particles: where one domain would refill its neighbour table the ranks cut the body again
(MigratingHalo), so a halo of the support plus the table's skin covers every neighbour, and the
ranks sum every neighbourhood in one domain's order. Every rank moves every rigid body: each
sums the pushes of its own particles on each body, and the ranks' sums are added in rank order
(RankRun.block_model), so every rank adds the same numbers in the same order. A total-Lagrangian run keeps its first
cut, its ownership and its ghosts: its neighbours are the reference configuration's. Every
formulation, momentum form and option of one domain is served; the rounds carry what each reads
(warpsph.parallel.halo.rounds_for, the eq. (8b) smoothing's own round).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from warpsph.core.bodies import body_constants
from warpsph.parallel.decomposition import RankLayout, decompose
from warpsph.parallel.halo import HaloExchange, rounds_for
from warpsph.core.model import Fields, Model, RankBlock, particle_masses
from warpsph.core.neighbours import TABLE_SKIN, NeighbourSearch
from warpsph.io.params import ParameterError, plan_steps
from warpsph.core.solver import InstabilityError, Solver

BODY_ARRAYS = ("body_translation", "body_velocity", "body_rotation", "body_angular_velocity")
"""The rigid bodies' motion in a State: every rank's, the same on all."""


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
                               body_id=None if problem.body_id is None else np.asarray(problem.body_id)[local],
                               interface_distance=problem.resolved_interface_distance[local])


class MigratingHalo(HaloExchange):
    """The ghost exchange of a run whose cut follows the particles: at each step where one
    domain would refill its neighbour table (some particle has moved half the skin since the last
    fill), the ranks gather their own particles, cut the body again at its current positions and
    take their new blocks and ghosts (the particles migrate); then every rank's fresh table is
    filled at that step's positions, as one domain's is. Between cuts no particle moves more
    than half the skin, so the halo of the support plus the skin covers every neighbour.

    The gather brings every particle to every rank (simple, and O(particles) per rank): a
    migration that sends each particle only to its new owner and neighbours is the scalable
    form, for later."""

    def __init__(self, comm, layout, problem, solver, halo: float, block_model, transport=None, rounds=None):
        """``block_model(layout)``: the Model of a rank's block (RankRun.block_model)."""
        super().__init__(comm, layout, transport, rounds)
        self.problem, self.solver, self.halo, self.block_model = problem, solver, halo, block_model
        self.migrations = 0
        """Cuts after the first."""

    def exchange(self, name: str, state, fields, previous=None) -> None:
        # the ghosts first: until their owners' positions arrive they stand where their own
        # (incomplete) sums moved them, and would vote for a cut one domain would not make
        super().exchange(name, state, fields)
        if name == "integration" and previous is not None:
            moved = self.solver.search.moved_half_skin(state.positions)
            if self.comm.allreduce(int(moved), op=_max_op()):
                self.migrate(state, previous)

    def migrate(self, state, previous) -> None:
        """A new cut at state's positions, mid-step: state's x, u, v, the starting state's
        densities, damage and dissipation (what the step's evaluation reads), the volumes of the
        starting densities and the step's accelerations and XSPH velocities (what the recorders
        read after the step), re-laid out for the new blocks."""
        slots = self.layout.owned_slots
        mine = {"positions": state.positions, "displacements": state.displacements, "velocities": state.velocities,
                "densities": previous.densities, "damage": previous.damage, "dissipation": previous.dissipation,
                "volumes": self.solver.fields.volumes, "acceleration": self.solver.fields.acceleration,
                "xsph_velocity": self.solver.fields.xsph_velocity}
        parts = self.comm.allgather((self.layout.owned, {k: a.numpy()[slots] for k, a in mine.items()}))
        whole = {}
        for key, values in parts[0][1].items():
            whole[key] = np.zeros((self.problem.particle_count,) + values.shape[1:], values.dtype)
            for owned, theirs in parts:
                whole[key][owned] = theirs[key]
        layout = decompose(whole["positions"], self.size, self.halo)[self.comm.Get_rank()]
        local = layout.local
        model = self.block_model(layout)
        fresh, spare = model.state(), model.state()
        # the bodies' motion is every rank's and stays; the particles' arrays take the new block
        for key in ("positions", "displacements", "velocities"):
            setattr(state, key, wp_array(whole[key][local], getattr(fresh, key)))
            setattr(previous, key, getattr(spare, key))  # written by the next step
        for key in ("densities", "damage", "dissipation"):
            setattr(previous, key, wp_array(whole[key][local], getattr(fresh, key)))
            setattr(state, key, getattr(fresh, key))  # this step's evaluation writes them
        old = self.solver.search
        search = NeighbourSearch(model.reference_positions, old.support_radius, True, skin=old.skin)
        search.agree = old.agree
        fields = Fields(model.particle_count, model.device)
        for key in ("volumes", "acceleration", "xsph_velocity"):  # the step's, which recorders read after it
            getattr(fields, key).assign(whole[key][local])
        self.solver.rebind(model, fields, search)
        self.layout = layout
        self.migrations += 1


def wp_array(values: np.ndarray, like):
    """values as a device array of like's dtype and device."""
    return wp.array(values, dtype=like.dtype, device=like.device)


class RankRun:
    """One rank's part of a decomposed run: its block of the problem, advanced a step at a time
    in step with the other ranks (every call is collective)."""

    def __init__(self, problem, comm, device="cpu", halo: float | None = None, migrate: bool = True,
                 velocities: np.ndarray | None = None, restart: dict | None = None, transport=None):
        """``halo`` [m]: the ghosts' width (default the support plus the table's skin).
        ``migrate``: cut again where one domain would refill its table (MigratingHalo); else keep
        the first cut, which needs a halo that covers the run's displacements (checked every step).
        A total-Lagrangian run keeps its first cut: its neighbours are the reference's.
        ``velocities``: every particle's initial velocity [m/s] (default: at rest). ``restart``: a
        checkpoint's arrays (DecomposedSimulation.snapshot): the run cuts the body where its last
        cut was, at the table's fill positions, refills the tables there and takes the state, so
        that it goes on as the uninterrupted run does. ``transport``: what moves the halo's
        buffers (warpsph.parallel.halo; default MPI through the host)."""
        support = problem.numerics.support_radius
        halo = support * (1.0 + TABLE_SKIN) if halo is None else float(halo)
        if halo <= support:
            raise ParameterError("halo", halo, f"a width beyond the support ({support:.6g} m)")
        # total-Lagrangian: the neighbours are the reference configuration's, so the first cut and
        # its ghosts serve the whole run, however far the particles move
        self.total_lagrangian = problem.numerics.formulation == "tlsph"
        migrate = migrate and not self.total_lagrangian
        problem.validate()  # the whole; a block may hold pieces of bodies, or rigid particles only
        # the whole body's interface distances, found once: every cut's blocks (a migrating run
        # cuts again and again) take their slices of them
        problem = dataclasses.replace(problem, interface_distance=problem.resolved_interface_distance)
        self.problem, self.comm, self.migrate, self.margin = problem, comm, migrate, 0.5 * (halo - support)
        self.device = device
        self.whole_bodies = body_constants(problem.resolved_body_id, particle_masses(problem), problem.positions,
                                           problem.spacing)
        cut_at = problem.positions if restart is None else restart["neighbour_table_filled_at"]
        layout = decompose(cut_at, comm.Get_size(), halo)[comm.Get_rank()]
        model = self.block_model(layout)
        self.solver = Solver(model, table_skin=(halo - support) / support if migrate else TABLE_SKIN)
        rounds = rounds_for(problem.numerics)
        self.exchange = self.solver.halo = (
            MigratingHalo(comm, layout, problem, self.solver, halo, self.block_model, transport, rounds) if migrate
            else HaloExchange(comm, layout, transport, rounds))
        # one domain refills its table when any particle has moved half the skin: so do all ranks
        # at once, which keeps each neighbourhood's order, and the sums, those of one domain
        self.solver.search.agree = lambda stale: comm.allreduce(stale, op=_max_op())
        self.state, self.spare = model.state(), model.state()
        self.steps, self.dt = plan_steps(problem.end_time, problem.time_step_cfl)
        self.step = 0
        self._guarded = (None, None)
        """(the cut, its own particles' slots on the device) the guard last checked."""
        if restart is not None:
            self._restore(restart, layout.local)
            return
        if velocities is not None:
            self.state.velocities.assign(np.asarray(velocities, np.float32)[layout.local])
        self.solver.initialise(self.state)

    def block_model(self, layout: RankLayout) -> Model:
        """The Model of the rank's block of ``layout``: the whole body's rigid-body constants, its
        own particles' accelerations alone pushing the bodies, the ranks' sums added in rank order."""
        own = np.isin(layout.local, layout.owned, assume_unique=True)
        block = RankBlock(self.problem.p_wave_speed, self.whole_bodies, own)
        model = Model.from_problem(subset_problem(self.problem, layout.local), self.device, block)
        model.bodies.reduce = self._sum_over_ranks
        return model

    def _sum_over_ranks(self, force, torque) -> None:
        """The bodies' force and torque: every rank's sums of its own particles' pushes, added in
        rank order (each rank adds the same float64 numbers in the same order)."""
        parts = self.comm.allgather(np.stack([force.numpy(), torque.numpy()]))
        total = parts[0].copy()
        for part in parts[1:]:
            total += part
        force.assign(total[0])
        torque.assign(total[1])

    def _restore(self, restart: dict, local: np.ndarray) -> None:
        for name in ("positions", "displacements", "velocities", "densities", "damage", "dissipation"):
            getattr(self.state, name).assign(np.asarray(restart[name])[local])
        for name in BODY_ARRAYS:  # every rank moves every body
            getattr(self.state, name).assign(np.asarray(restart[name]))
        self.spare.densities.assign(np.asarray(restart["previous_densities"])[local])
        self.spare.damage.assign(np.asarray(restart["previous_damage"])[local])
        self.state.time, self.step = float(restart["time"]), int(restart["step"])
        search = self.solver.search
        search.refill(wp.array(np.asarray(restart["neighbour_table_filled_at"], np.float32)[local], dtype=wp.vec3,
                               device=search.device))
        self.solver.evaluate(self.state, self.spare.densities, self.spare.damage)

    @property
    def layout(self) -> RankLayout:
        return self.exchange.layout

    @property
    def model(self) -> Model:
        return self.solver.model

    @property
    def fields(self):
        return self.solver.fields

    def advance(self) -> None:
        """One step on every rank."""
        self.solver.step(self.state, self.spare, self.dt)
        self.state, self.spare = self.spare, self.state
        self.step += 1
        if not self.migrate and not self.total_lagrangian:
            owned = self.layout.owned_slots
            moved = float(np.sqrt((self.state.displacements.numpy()[owned] ** 2).sum(axis=1)).max())
            moved = self.comm.allreduce(moved, op=_max_op())
            if moved > self.margin:
                raise ParameterError("halo", 2 * self.margin, f"a halo wider than the support by twice the largest "
                                     f"displacement (a particle moved {moved:.4g} m by step {self.step}), or migrate")

    def check(self, speed_limit: float) -> None:
        """The instability guard on every rank at once, over each rank's own particles (a ghost's
        correction matrix is its truncated neighbourhood's), reported as one domain reports it:
        the worst guard code of any particle, at the largest global index that has one. One
        rank's failure is every rank's, so none is left waiting in an exchange."""
        from mpi4py import MPI

        layout = self.layout
        if self._guarded[0] is not layout:
            slots = wp.array(layout.owned_slots.astype(np.int32), dtype=wp.int32, device=self.solver.device)
            self._guarded = (layout, slots)
        status, local = self.solver.guard(self.state, speed_limit, self._guarded[1])
        worst = self.comm.allreduce(status, op=MPI.MAX)
        if not worst:
            return
        candidate = int(layout.local[local]) if status else -1
        particle = self.comm.allreduce(candidate, op=MPI.MAX)
        mine = None
        if status and candidate == particle:
            error = self.solver.instability(self.state, self.step, speed_limit, worst, local, reported_as=particle)
            mine = (error.step, error.time, error.particle, error.quantity)
        raise InstabilityError(*next(e for e in self.comm.allgather(mine) if e is not None))


def run_decomposed(problem, comm, device="cpu", halo: float | None = None, on_step=None,
                   migrate: bool = True) -> RankRun:
    """Run the problem to its end on comm's ranks (each calls this), the guard every 50 steps;
    ``on_step(step, state, fields, run)`` after each step (RankRun for the rest)."""
    run = RankRun(problem, comm, device, halo, migrate)
    while run.step < run.steps:
        run.advance()
        if run.step % 50 == 0:
            run.check(problem.resolved_speed_limit)
        if on_step is not None:
            on_step(run.step, run.state, run.fields, run)
    return run


def _max_op():
    from mpi4py import MPI

    return MPI.MAX
