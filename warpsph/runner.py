"""The time loop: steps, the instability guard, output frames, a station history, progress."""

from __future__ import annotations

import json
import time as wallclock
from dataclasses import dataclass, field

import numpy as np
import warp as wp

import warpsph.kernels.diagnostics as diagnostics
from warpsph.model import Fields, Model, State
from warpsph.output import PvdSeries, atomic_write
from warpsph.params import plan_steps
from warpsph.solver import InstabilityError, Solver, load_kernels

CHECK_EVERY_STEPS = 25
"""Steps between two instability checks (each costs one device-to-host copy of one int)."""


def host_cpu() -> str:
    """The CPU model name (Linux /proc/cpuinfo), else what the platform module knows."""
    import platform

    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def source_commit() -> str | None:
    """The git commit of the warpsph source tree this run uses, if it runs from a checkout
    (with '+dirty' for uncommitted changes); None for an installed copy. WARPSPH_SOURCE_COMMIT,
    when set, names it instead: a copy of a working tree sent to another machine can carry a
    stale .git of its own, so the job that sends it says which commit it is."""
    import os
    import subprocess
    from pathlib import Path

    if os.environ.get("WARPSPH_SOURCE_COMMIT"):
        return os.environ["WARPSPH_SOURCE_COMMIT"]
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (sha + ("+dirty" if dirty else "")) if sha else None


def time_step(model: Model) -> tuple[float, float]:
    """CFL time step dt = C dx / c_p [s] (c_p the dilatational wave speed), and c_p [m/s]."""
    c = model.material.p_wave_speed
    return model.numerics.courant * model.spacing / c, c


def frame_data(model: Model, state: State, fields: Fields) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points [m] and point data of one VTU frame (SI units, float32 as computed)."""
    strain = fields.strain.numpy().reshape(-1, 9)
    stress = fields.stress_pk1.numpy().reshape(-1, 9)
    data = {
        "displacement": state.displacements.numpy(),
        "velocity": state.velocities.numpy(),
        "damage": state.damage.numpy(),
        "strain_xx": strain[:, 0].copy(),
        "stress_xx": stress[:, 0].copy(),
        "density": state.densities.numpy(),
        "shepard_sum": fields.shepard_sum.numpy(),
        "neighbour_count": fields.neighbour_count.numpy(),
        "nonlocal_strain": fields.nonlocal_strain.numpy(),
        "strain": strain,
        "stress": stress,
        "cauchy_stress": fields.stress_cauchy.numpy().reshape(-1, 9),
        "driven": model.is_driven.numpy(),
    }
    return state.positions.numpy(), data


@dataclass
class RunResult:
    """What a finished (or stopped) run leaves behind."""

    state: State
    fields: Fields
    steps: int
    dt: float
    history_time: np.ndarray
    history: np.ndarray
    """(steps + 1, 3): strain_xx, P_xx [Pa], D of the recorded station at each step."""
    wall_time: float
    """Seconds in the time loop, output included, compilation excluded."""
    frames: list = field(default_factory=list)
    failure: InstabilityError | None = None
    interrupted: bool = False
    """True when stop_requested() ended the run early (a checkpoint was written)."""
    initial_neighbour_count: np.ndarray | None = None
    """Neighbours of each particle in the reference configuration."""
    energy: np.ndarray | None = None
    """(samples, 5): t [s], work done by the driven ends (with the grip's impulsive start),
    kinetic, elastic, dissipated = work - kinetic - elastic [J]."""


def energies(masses: np.ndarray, state: State, fields: Fields, rest_volumes: np.ndarray) -> tuple[float, float]:
    """Kinetic sum m v^2 / 2 and stored elastic energy sum V0 P:eps / 2 [J], in float64 on the host
    (P is the damaged secant stress, so this is the energy a secant unloading would return). With
    eq. (8b) the stress the momentum balance uses is an average; the stored energy is still each
    particle's own, the local P against its own strain (eq. 8a's average of it sums to the same
    to within the Shepard normalisation)."""
    v = state.velocities.numpy().astype(np.float64)
    local = fields.local_stress_pk1 if fields.local_stress_pk1 is not None else fields.stress_pk1
    p = local.numpy().astype(np.float64)
    e = fields.strain.numpy().astype(np.float64)
    kinetic = 0.5 * float(np.sum(masses * np.einsum("ia,ia->i", v, v)))
    elastic = 0.5 * float(np.sum(rest_volumes * np.einsum("iab,iab->i", p, e)))
    return kinetic, elastic


ENERGY_SAMPLES = 200
"""Energy balance samples per run (each copies v, P and eps to the host)."""


CHECKPOINT_ARRAYS = ("positions", "displacements", "velocities", "densities", "damage")


def run(model: Model, end_time: float, frames: int, series: PvdSeries | None,
        history_members: np.ndarray, progress: bool = False, on_frame=None, on_history=None,
        speed_limit: float | None = None, checkpoint_path=None, checkpoint_every: int = 0,
        restart: dict | None = None, stop_requested=None, observers=()) -> RunResult:
    """Integrate from rest (or from ``restart``, a checkpoint's arrays) to end_time [s] with
    frames + 1 output frames (t = 0 included).

    At each frame, after the instability check (particles faster than ``speed_limit`` [m/s],
    default c/2, or non-finite), the state is written to ``series`` and passed to
    ``on_frame(state, fields)``, and the station history so far to ``on_history(times, rows)``,
    each if given. The energy balance is sampled about ENERGY_SAMPLES times. Every
    ``checkpoint_every`` steps, and when ``stop_requested()`` turns true (checked at each step
    boundary; the run then ends early), the whole state is written to ``checkpoint_path``.
    A run resumed from a checkpoint continues bit for bit on the same CPU: the checkpoint keeps
    the previous step's densities and damage, from which the fields are re-evaluated exactly,
    and the neighbour table, whose order the sums follow.

    ``observers`` see every step: ``observe(step, state, fields, history)`` after the station
    history has recorded it (history is the device array of its rows), ``snapshot()`` gives the
    arrays a checkpoint keeps for them and ``restore(restart)`` takes them back.
    """
    load_kernels(model.device)
    solver = Solver(model)
    state, spare = model.state(), model.state()
    if restart is None:
        solver.initialise(state)
        initial_neighbours = solver.fields.neighbour_count.numpy().copy()
    else:
        for name in CHECKPOINT_ARRAYS:
            getattr(state, name).assign(restart[name])
        spare.densities.assign(restart["previous_densities"])
        spare.damage.assign(restart["previous_damage"])
        state.time = float(restart["time"])
        solver.search.restore(restart)
        solver.evaluate(state, spare.densities, spare.damage)
        for observer in observers:
            observer.restore(restart)
        initial_neighbours = np.asarray(restart["initial_neighbour_count"])
    limit = speed_limit if speed_limit is not None else 0.5 * model.material.wave_speed

    dt_cfl, _ = time_step(model)
    steps, dt = plan_steps(end_time, dt_cfl)
    frame_steps = {round(k * steps / frames) for k in range(frames + 1)}
    members = wp.array(np.asarray(history_members, np.int32), dtype=wp.int32, device=model.device)
    history = wp.zeros(steps + 1, dtype=wp.vec3, device=model.device)
    first = 1
    if restart is not None:
        first = int(restart["step"]) + 1
        rows = np.zeros((steps + 1, 3), dtype=np.float32)
        rows[: first] = restart["history"]
        history.assign(rows)

    driven = wp.array(np.flatnonzero(model.is_driven.numpy()).astype(np.int32), dtype=wp.int32, device=model.device)
    # the grip starts impulsively at t = 0: the kinetic energy it is given then counts as work input
    drive = model.driven_velocity.numpy().astype(np.float64)
    start_energy = 0.5 * float(np.sum(model.masses.numpy() * model.is_driven.numpy() * np.einsum("ia,ia->i", drive, drive)))
    work = wp.zeros(1, dtype=wp.float64, device=model.device)
    host_masses = model.masses.numpy().astype(np.float64)
    rest_volumes = host_masses / model.material.density
    energy_every = max(1, steps // ENERGY_SAMPLES)
    energy_rows = []
    if restart is not None:
        work.assign(np.asarray([float(restart["work"])], dtype=np.float64))
        energy_rows = [tuple(row) for row in np.asarray(restart["energy"])]
        if series is not None:
            series.frames = [(float(t), str(f)) for t, f in json.loads(str(restart["frames"]))]

    def save_checkpoint(n: int) -> None:
        arrays = {name: getattr(state, name).numpy() for name in CHECKPOINT_ARRAYS}
        arrays.update(previous_densities=spare.densities.numpy(), previous_damage=spare.damage.numpy(),
                      time=np.float64(state.time), step=np.int64(n), history=history.numpy()[: n + 1],
                      energy=np.array(energy_rows, dtype=np.float64).reshape(-1, 5), work=work.numpy()[0],
                      frames=json.dumps(series.frames if series is not None else []),
                      initial_neighbour_count=initial_neighbours, **solver.search.snapshot())
        for observer in observers:
            arrays.update(observer.snapshot())

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        atomic_write(checkpoint_path, write)

    def sample_energy() -> None:
        kinetic, elastic = energies(host_masses, state, solver.fields, rest_volumes)
        w = float(work.numpy()[0]) + (start_energy if state.time > 0.0 else 0.0)
        energy_rows.append((state.time, w, kinetic, elastic, w - kinetic - elastic))

    def record(slot: int) -> None:
        wp.launch(diagnostics.record_station_history, dim=1, device=model.device,
                  inputs=[members, solver.fields.strain, solver.fields.stress_pk1, state.damage, slot],
                  outputs=[history])

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=steps, initial=first - 1, unit="step", desc="warpsph", leave=True, dynamic_ncols=True)

    failure = None
    start = wallclock.perf_counter()

    def frame(n: int) -> None:
        if series is not None:
            series.add(state.time, *frame_data(model, state, solver.fields))
        if on_frame is not None:
            on_frame(state, solver.fields)
        if on_history is not None:
            on_history(np.arange(n + 1) * dt, history.numpy()[: n + 1])

    interrupted = False
    if restart is None:
        record(0)
        frame(0)
        sample_energy()
    done = first - 1
    try:
        for n in range(first, steps + 1):
            if stop_requested is not None and stop_requested():
                save_checkpoint(n - 1)
                interrupted = True
                break
            solver.step(state, spare, dt)
            wp.launch(diagnostics.accumulate_boundary_work, dim=1, device=model.device,
                      inputs=[driven, model.masses, solver.fields.acceleration, model.driven_velocity, dt],
                      outputs=[work])
            state, spare = spare, state
            record(n)
            for observer in observers:
                observer.observe(n, state, solver.fields, history)
            done = n
            if n % energy_every == 0 or n == steps:
                sample_energy()
            if n % CHECK_EVERY_STEPS == 0 or n in frame_steps:
                solver.check(state, n, limit)
                if n in frame_steps:
                    frame(n)
            if checkpoint_every and checkpoint_path is not None and n % checkpoint_every == 0 and n < steps:
                save_checkpoint(n)
            if bar is not None:
                bar.update(1)
    except InstabilityError as error:
        failure = error
    finally:
        if bar is not None:
            bar.close()
    wp.synchronize_device(model.device)
    wall = wallclock.perf_counter() - start
    times = np.arange(done + 1) * dt
    return RunResult(state=state, fields=solver.fields, steps=done, dt=dt, history_time=times,
                     history=history.numpy()[: done + 1], wall_time=wall, energy=np.array(energy_rows),
                     initial_neighbour_count=initial_neighbours, interrupted=interrupted,
                     frames=list(series.frames) if series is not None else [], failure=failure)
