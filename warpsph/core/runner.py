"""The time loop: a :class:`Simulation` (a model, its solver, two states, the step plan), advanced
step by step under the instability guard, with recorders (warpsph.core.recorders) that see every
step and frame and keep their own part of a checkpoint.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass

import numpy as np
import warp as wp

from warpsph.core.model import Model
from warpsph.io.output import atomic_write
from warpsph.io.params import plan_steps
from warpsph.core.solver import InstabilityError, Solver, load_kernels

CHECK_EVERY_STEPS = 25
"""Steps between two instability checks (each costs one device-to-host copy of one int)."""

STATE_ARRAYS = ("positions", "displacements", "velocities", "densities", "damage", "dissipation",
                "body_translation", "body_velocity", "body_rotation", "body_angular_velocity")


def time_step(model: Model) -> tuple[float, float]:
    """CFL time step dt = C dx / c_p [s], c_p the fastest material's dilatational wave speed, and
    that c_p [m/s]."""
    c = model.p_wave_speed
    return model.numerics.courant * model.spacing / c, c


class Simulation:
    """A model advancing in time from rest, or from a checkpoint's arrays (``restart``)."""

    def __init__(self, model: Model, end_time: float, frames: int, speed_limit: float, restart: dict | None = None):
        load_kernels(model.device)
        self.model = model
        self.solver = Solver(model)
        self.state, self.spare = model.state(), model.state()
        self.steps, self.dt = plan_steps(end_time, time_step(model)[0])
        self.frame_steps = {round(k * self.steps / frames) for k in range(frames + 1)}
        self.speed_limit = speed_limit
        self.step = 0
        self.converged_at: int | None = None
        """The step at which a recorder found the body at rest (dynamic relaxation): the run ends."""
        if restart is None:
            self.solver.initialise(self.state)
            self.initial_neighbour_count = self.solver.fields.neighbour_count.numpy().copy()
        else:
            self._restore(restart)

    @property
    def fields(self):
        return self.solver.fields

    @property
    def time(self) -> float:
        return self.state.time

    def _restore(self, restart: dict) -> None:
        """The checkpoint keeps the previous step's densities and damage, from which the fields are
        re-evaluated exactly, and the neighbour table, whose order the sums follow: a resumed run
        continues bit for bit on the same device."""
        for name in STATE_ARRAYS:
            getattr(self.state, name).assign(restart[name])
        self.spare.densities.assign(restart["previous_densities"])
        self.spare.damage.assign(restart["previous_damage"])
        self.state.time = float(restart["time"])
        self.step = int(restart["step"])
        self.solver.search.restore(restart)
        self.solver.evaluate(self.state, self.spare.densities, self.spare.damage)
        self.initial_neighbour_count = np.asarray(restart["initial_neighbour_count"])

    def advance(self) -> None:
        """One time step; the previous state becomes the spare."""
        self.solver.step(self.state, self.spare, self.dt)
        self.state, self.spare = self.spare, self.state
        self.step += 1

    def after_recorders(self) -> None:
        """After the recorders have seen a step (a decomposed run's ranks agree on their verdict
        there)."""

    def check(self) -> None:
        self.solver.check(self.state, self.step, self.speed_limit)

    def snapshot(self) -> dict:
        """The arrays a checkpoint keeps of the simulation itself."""
        arrays = {name: getattr(self.state, name).numpy() for name in STATE_ARRAYS}
        arrays.update(previous_densities=self.spare.densities.numpy(), previous_damage=self.spare.damage.numpy(),
                      time=np.float64(self.state.time), step=np.int64(self.step),
                      initial_neighbour_count=self.initial_neighbour_count, **self.solver.search.snapshot())
        return arrays


@dataclass
class Outcome:
    """How a run ended."""

    status: str
    """'completed', 'unstable' or 'interrupted' (stop_requested; a checkpoint was written)."""
    wall_time: float
    """Seconds in the time loop, output included, compilation excluded."""
    steps_run: int
    """Steps taken by this call (a resumed run counts from where it resumed)."""
    failure: InstabilityError | None = None


def save_checkpoint(path, simulation: Simulation, recorders) -> None:
    arrays = simulation.snapshot()
    if arrays is None:  # a decomposed run's rank other than 0: rank 0 writes the whole body's
        return
    for recorder in recorders:
        arrays.update(recorder.snapshot())

    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    atomic_write(path, write)


def run(simulation: Simulation, recorders=(), progress: bool = False, checkpoint_path=None,
        checkpoint_every: int = 0, stop_requested=None) -> Outcome:
    """Advance to the end, or to an instability, or until ``stop_requested()`` turns true (checked
    at each step boundary; the state is then checkpointed to ``checkpoint_path``). Recorders see
    the start (fresh runs), every step, every frame after the guard has passed it, and give their
    checkpoint arrays; a checkpoint is also written every ``checkpoint_every`` steps. A recorder
    that sets ``sim.converged_at`` (warpsph.core.relaxation) ends the run there, completed."""
    sim, first = simulation, simulation.step
    if first == 0:
        for recorder in recorders:
            recorder.start(sim)
        for recorder in recorders:
            recorder.frame(sim)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=sim.steps, initial=first, unit="step", desc="warpsph", leave=True, dynamic_ncols=True)
    status, failure = "completed", None
    start = wallclock.perf_counter()
    try:
        while sim.step < sim.steps and sim.converged_at is None:
            if stop_requested is not None and stop_requested():
                save_checkpoint(checkpoint_path, sim, recorders)
                status = "interrupted"
                break
            _one_step(sim, recorders)
            if checkpoint_every and checkpoint_path is not None and sim.step % checkpoint_every == 0 \
                    and sim.step < sim.steps:
                save_checkpoint(checkpoint_path, sim, recorders)
            if bar is not None:
                bar.update(1)
    except InstabilityError as error:
        status, failure = "unstable", error
    finally:
        if bar is not None:
            bar.close()
    wp.synchronize_device(sim.model.device)
    return Outcome(status, wallclock.perf_counter() - start, sim.step - first, failure)


def _one_step(sim: Simulation, recorders) -> None:
    sim.advance()
    for recorder in recorders:
        recorder.after_step(sim)
    sim.after_recorders()
    n = sim.step
    last = n in sim.frame_steps or sim.converged_at is not None  # a relaxed run's final state is a frame
    if n % CHECK_EVERY_STEPS == 0 or last:
        sim.check()
        if last:
            for recorder in recorders:
                recorder.frame(sim)
