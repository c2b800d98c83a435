"""The dynamically pulled strain-softening bar (BAR.md sections 1, 5, 6).

A 3D bar of N x M x M particles on a cubic lattice at cell centres (spacing dx = length / N),
x from -length/2 to +length/2, both ends pulled outward at the end velocity v. Particles are
numbered in hash-grid cell order (:func:`warpsph.model.cell_order`), not lattice order; every
per-particle array of :class:`BarGeometry` follows that numbering. The end layers
that the kernel support spans (ceil(support/dx) at each end) move rigidly at +-v; damage is kept
out of the grip zone, within support + dx of the innermost driven layer (BAR.md 3.10 and 7).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warpsph.analysis import PAPER_PEAK_DAMAGE, crossing_time, damage_peaks, damage_summary
from warpsph.model import Model, cell_order
from warpsph.params import BarSetup

PROFILE_HEADER = ["x", "damage", "u_x", "v_x", "strain_xx", "stress_xx"]
CENTRE_HEADER = ["t", "strain_xx", "stress_xx", "damage"]
ENERGY_HEADER = ["t", "external_work", "kinetic", "elastic", "dissipated"]
@dataclass
class BarGeometry:
    """Host-side lattice of the bar."""

    positions: np.ndarray
    """Reference positions X [m], (n, 3)."""
    station: np.ndarray
    """Index of each particle's x station, 0..N-1."""
    station_x: np.ndarray
    """Reference x of each station [m]."""
    is_driven: np.ndarray
    driven_velocity: np.ndarray
    damage_allowed: np.ndarray
    centre_members: np.ndarray
    """Particles of the centre station(s): the one at x = 0 for odd N, the two nearest for even N."""


def build_geometry(setup: BarSetup, particle_order: str = "cell") -> BarGeometry:
    """The bar's particles numbered in hash-grid cell order, or in lattice order (x station, then
    y, then z) with particle_order="lattice" (``warpsph bench --particle-order`` measures both)."""
    n, m, dx = setup.particles, setup.resolved_layers, setup.spacing
    half = setup.half_length
    station_x = -half + (np.arange(n) + 0.5) * dx
    across = (np.arange(m) - 0.5 * (m - 1)) * dx
    sx, sy, sz = np.meshgrid(np.arange(n), np.arange(m), np.arange(m), indexing="ij")
    lattice = np.stack([station_x[sx.ravel()], across[sy.ravel()], across[sz.ravel()]], axis=1)
    order = cell_order(lattice, setup.numerics.support_radius) if particle_order == "cell" else np.arange(len(lattice))
    positions, station = lattice[order], sx.ravel()[order]

    driven_layers = setup.driven_layers
    left, right = station < driven_layers, station >= n - driven_layers
    is_driven = (left | right).astype(np.int32)
    velocity = setup.resolved_velocity
    driven_velocity = np.zeros_like(positions)
    driven_velocity[left, 0] = -velocity
    driven_velocity[right, 0] = velocity

    inner_driven_x = half - (driven_layers - 0.5) * dx
    grip = setup.numerics.support_radius + dx
    damage_allowed = (inner_driven_x - np.abs(positions[:, 0]) > grip * (1.0 + 1e-6)).astype(np.int32)

    centre_stations = [n // 2] if n % 2 else [n // 2 - 1, n // 2]
    centre_members = np.flatnonzero(np.isin(station, centre_stations)).astype(np.int32)
    return BarGeometry(positions, station, station_x, is_driven, driven_velocity, damage_allowed, centre_members)


def build_model(setup: BarSetup, geometry: BarGeometry, device) -> Model:
    volumes = np.full(geometry.positions.shape[0], setup.spacing**3)
    return Model.from_particles(geometry.positions, volumes, geometry.is_driven, geometry.driven_velocity,
                                geometry.damage_allowed, setup.spacing, setup.material, setup.numerics, device)


def section_average(values: np.ndarray, station: np.ndarray, stations: int) -> np.ndarray:
    """Mean of a per-particle quantity over each x station's cross-section."""
    return np.bincount(station, weights=values, minlength=stations) / np.bincount(station, minlength=stations)


def profile_columns(geometry: BarGeometry, damage, displacement, velocity, strain_xx, stress_xx) -> list[np.ndarray]:
    """Columns of profile.csv in PROFILE_HEADER order."""
    stations = geometry.station_x.shape[0]
    avg = lambda q: section_average(np.asarray(q, np.float64), geometry.station, stations)  # noqa: E731
    return [geometry.station_x, avg(damage), avg(displacement[:, 0]), avg(velocity[:, 0]), avg(strain_xx),
            avg(stress_xx)]


def state_profile(geometry: BarGeometry, state, fields) -> list[np.ndarray]:
    """profile.csv's columns of an evaluated state (section means per x station)."""
    return profile_columns(geometry, state.damage.numpy(), state.displacements.numpy(), state.velocities.numpy(),
                           fields.strain.numpy()[:, 0, 0], fields.stress_pk1.numpy()[:, 0, 0])


def zone_record(x: np.ndarray, damage: np.ndarray) -> dict:
    """run.json's damage summary of a profile: peak, both widths, and the peaks along the bar."""
    return {**damage_summary(x, damage), **damage_peaks(x, damage)}


class ProfileRecorder:
    """The end-time profile's columns at one moment of the run: the first time the centre
    station's damage reaches ``level``, or the time ``at`` [s]. The moment falls between two steps;
    the recorder keeps the profile of each step once it is near (the centre damaged, or within a
    step of ``at``) and interpolates the two that bracket the moment linearly in time, so the
    recorded centre damage is the level itself. If the centre jumps from no damage past the level
    in one step, the step past it is taken as it is (``interpolated`` False).

    Reading the centre's damage costs one device-to-host copy of one row per step."""

    def __init__(self, geometry: BarGeometry, name: str, dt: float, level: float | None = None,
                 at: float | None = None):
        """dt: the run's time step [s]; exactly one of level [-] and at [s]."""
        self.geometry, self.name, self.dt, self.level, self.at = geometry, name, dt, level, at
        self.previous = None
        """(time [s], centre D, columns) of the last step kept."""
        self.captured = None
        """(time [s], interpolated, columns) once the moment has passed."""

    def _columns(self, state, fields) -> np.ndarray:
        return np.asarray(state_profile(self.geometry, state, fields), dtype=np.float64)

    def observe(self, step: int, state, fields, history) -> None:
        if self.captured is not None:
            return
        t = state.time
        if self.level is not None:
            centre = float(history[step: step + 1].numpy()[0][2])
            near, passed = centre > 0.0, centre >= self.level
            where = lambda prev: (self.level - prev[1]) / (centre - prev[1])  # noqa: E731
        else:
            centre = 0.0
            # the step's time carries the round-off of its sum of time steps
            near, passed = t >= self.at - 1.5 * self.dt, t >= self.at - 1e-6 * self.dt
            where = lambda prev: (self.at - prev[0]) / (t - prev[0])  # noqa: E731
        if not near:
            self.previous = None
            return
        columns = self._columns(state, fields)
        if passed:
            if self.previous is None:
                self.captured = (t, False, columns)
            else:
                f = where(self.previous)
                self.captured = (self.previous[0] + f * (t - self.previous[0]), True,
                                 self.previous[2] + f * (columns - self.previous[2]))
        else:
            self.previous = (t, centre, columns)

    def snapshot(self) -> dict:
        empty = np.zeros((0, 0))
        return {f"{self.name}_previous": np.array([]) if self.previous is None else np.array(self.previous[:2]),
                f"{self.name}_previous_columns": empty if self.previous is None else self.previous[2],
                f"{self.name}_captured": np.array([]) if self.captured is None else np.array(self.captured[:2], float),
                f"{self.name}_captured_columns": empty if self.captured is None else self.captured[2]}

    def restore(self, restart: dict) -> None:
        previous, captured = restart.get(f"{self.name}_previous"), restart.get(f"{self.name}_captured")
        if previous is not None and previous.size:
            self.previous = (float(previous[0]), float(previous[1]), restart[f"{self.name}_previous_columns"])
        if captured is not None and captured.size:
            self.captured = (float(captured[0]), bool(captured[1]), restart[f"{self.name}_captured_columns"])

    def summary(self) -> dict | None:
        """The moment's time, centre damage, zone widths and peaks, for run.json; None if it never came."""
        if self.captured is None:
            return None
        t, interpolated, columns = self.captured
        x, d = columns[0], columns[1]
        centre_stations = np.unique(self.geometry.station[self.geometry.centre_members])
        return {"time": t, "interpolated": interpolated, "centre_damage": float(d[centre_stations].mean()),
                **zone_record(x, d)}

    def write(self, path: Path) -> None:
        """The recorded profile as a CSV of profile.csv's columns (nothing if it never came)."""
        from warpsph.output import write_csv

        if self.captured is not None:
            write_csv(path, PROFILE_HEADER, list(self.captured[2]))


def simulate_bar(setup: BarSetup, device, frames: int | None = None, on_frame=None, particle_order: str = "cell"):
    """Run the bar without writing files: (geometry, RunResult). For tests and studies."""
    from warpsph.runner import run

    setup.validate()
    geometry = build_geometry(setup, particle_order)
    model = build_model(setup, geometry, device)
    result = run(model, setup.resolved_end_time, frames or setup.frames, None, geometry.centre_members,
                 on_frame=on_frame, speed_limit=setup.speed_limit)
    return geometry, result


CHECKPOINT_NAME = "checkpoint.npz"
PROFILE_AT_LEVEL = "at_0.28"
"""Name of the recorder (run.json key, profile_<name>.csv) of the moment the centre's D first
reaches the paper's 0.28."""
PROFILE_AT_TIME = "at_time"
"""Name of the recorder of the moment --profile-at names."""


def setup_from_record(parameters: dict) -> BarSetup:
    """The BarSetup a run.json's parameters describe (defaults already resolved there)."""
    from warpsph.params import Material, Numerics

    fields = {k: parameters[k] for k in ("particles", "layers", "length", "velocity", "end_time", "frames")}
    fields["profile_time"] = parameters.get("profile_time")
    return BarSetup(**fields, material=Material(**parameters["material"]), numerics=Numerics(**parameters["numerics"]))


def load_checkpoint(out_dir: Path) -> dict:
    """The arrays of a run directory's checkpoint."""
    with np.load(Path(out_dir) / CHECKPOINT_NAME, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def run_bar(setup: BarSetup, out_dir: Path, device, progress: bool = False, log=print, checkpoint_every: int = 0,
            restart: dict | None = None, stop_requested=None) -> dict:
    """Run the bar, writing bar.pvd + frames, profile.csv, centre.csv, energy.csv and run.json into
    out_dir (an existing, writable directory). run.json is written first with status 'running';
    the frames, the .pvd and centre.csv are rewritten as the run goes.

    Returns the run record (the content of run.json). A run that goes unstable stops, keeps its
    frames, records the failure in run.json and raises :class:`warpsph.solver.InstabilityError`.
    """
    import os
    import time as wallclock

    import warp as wp

    from warpsph import __version__
    from warpsph.output import PvdSeries, write_csv, write_json
    from warpsph.params import plan_steps
    from warpsph.runner import host_cpu, run, source_commit, time_step

    started = wallclock.perf_counter()
    out_dir = Path(out_dir)
    geometry = build_geometry(setup)
    model = build_model(setup, geometry, device)
    dt_cfl, c_p = time_step(model)
    end_time = setup.resolved_end_time
    particles = geometry.positions.shape[0]
    log(f"bar: {setup.particles} x {setup.resolved_layers} x {setup.resolved_layers} = {particles} particles, "
        f"dx = {setup.spacing * 1e3:.4g} mm, support = {setup.numerics.support_radius * 1e3:.4g} mm "
        f"(h = {setup.numerics.smoothing_length * 1e3:.4g} mm, convention {setup.numerics.kernel_support}), "
        f"v = {setup.resolved_velocity:.4g} m/s, t_end = {end_time * 1e6:.4g} us, {setup.numerics.formulation}, "
        f"device {model.device}")

    record = {
        "warpsph_version": __version__,
        "source_commit": source_commit(),
        "scenario": "bar",
        "status": "running",
        "parameters": setup.to_dict(),
        "derived": {
            "particles_total": particles,
            "spacing": setup.spacing,
            "support_radius": setup.numerics.support_radius,
            "support_over_spacing": setup.numerics.support_radius / setup.spacing,
            "wave_speed": setup.material.wave_speed,
            "p_wave_speed": c_p,
            "wave_strain": setup.wave_strain,
            "time_step_cfl": dt_cfl,
            "steps_planned": setup.steps,
            "driven_layers_each_end": setup.driven_layers,
            "damage_free_particles": int(particles - geometry.damage_allowed.sum()),
            "speed_limit": setup.speed_limit,
            "load_warning": setup.load_warning(),
            "grip_warning": setup.grip_warning(),
        },
        "device": str(model.device),
        "device_name": model.device.name,
        "host_cpu": host_cpu(),
        "host_cores": os.cpu_count(),
        "warp_version": wp.config.version,
        "checkpoint_every": checkpoint_every,
    }
    if restart is not None:
        record["resumed_from_step"] = int(restart["step"])
    write_json(out_dir / "run.json", record)
    series = PvdSeries(out_dir, "bar")

    def write_history(times, rows):
        write_csv(out_dir / "centre.csv", CENTRE_HEADER, [times, rows[:, 0], rows[:, 1], rows[:, 2]])

    dt = plan_steps(end_time, dt_cfl)[1]
    recorders = [ProfileRecorder(geometry, PROFILE_AT_LEVEL, dt, level=PAPER_PEAK_DAMAGE)]
    if setup.profile_time is not None:
        recorders.append(ProfileRecorder(geometry, PROFILE_AT_TIME, dt, at=setup.profile_time))
    result = run(model, end_time, setup.frames, series, geometry.centre_members, progress=progress,
                 on_history=write_history, speed_limit=setup.speed_limit, checkpoint_path=out_dir / CHECKPOINT_NAME,
                 checkpoint_every=checkpoint_every, restart=restart, stop_requested=stop_requested,
                 observers=recorders)

    counts = result.initial_neighbour_count
    record["status"] = "unstable" if result.failure is not None else "interrupted" if result.interrupted else "completed"
    record["derived"].update({
        "time_step": result.dt,
        "steps": result.steps,
        "neighbours_min": int(counts.min()),
        "neighbours_max": int(counts.max()),
        "neighbours_mean": float(counts.mean()),
    })
    record.update({
        "frames": [{"time": t, "file": f} for t, f in result.frames],
        "loop_wall_time_s": result.wall_time,
        "particle_steps_per_s": (particles * (result.steps - (int(restart["step"]) if restart is not None else 0))
                                 / result.wall_time) if result.wall_time > 0 else None,
    })
    if result.interrupted:
        write_history(result.history_time, result.history)
        write_csv(out_dir / "energy.csv", ENERGY_HEADER, list(result.energy.T))
        record["total_wall_time_s"] = wallclock.perf_counter() - started
        write_json(out_dir / "run.json", record)
        return record
    if result.failure is not None:
        record["failure"] = {"step": result.failure.step, "time": result.failure.time,
                             "particle": result.failure.particle, "quantity": result.failure.quantity,
                             "message": str(result.failure)}
    else:
        columns = state_profile(geometry, result.state, result.fields)
        write_csv(out_dir / "profile.csv", PROFILE_HEADER, columns)
        record["damage"] = zone_record(columns[0], columns[1])
        for recorder in recorders:
            record[recorder.name] = recorder.summary()
            recorder.write(out_dir / f"profile_{recorder.name}.csv")
        centre_d = result.history[:, 2]
        record["damage"]["centre_final"] = float(centre_d[-1])
        record["damage"]["centre_time_to_0.28"] = crossing_time(result.history_time, centre_d, PAPER_PEAK_DAMAGE)
    write_csv(out_dir / "energy.csv", ENERGY_HEADER, list(result.energy.T))
    write_history(result.history_time, result.history)
    record["total_wall_time_s"] = wallclock.perf_counter() - started
    write_json(out_dir / "run.json", record)
    if result.failure is not None:
        raise result.failure
    return record
