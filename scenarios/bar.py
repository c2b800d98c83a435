"""The dynamically pulled strain-softening bar (docs/theory_bar_problem.md, 'The 1D bar and its exact solution';
docs/theory_bar_problem.md, 'Table 1's load cannot damage the bar').

A 3D bar of N x M x M particles on a cubic lattice at cell centres (spacing dx = length / N),
x from -length/2 to +length/2, both ends pulled outward at the end velocity v. Particles are
numbered in hash-grid cell order (:func:`warpsph.core.model.cell_order`), not lattice order; every
per-particle array of :class:`BarGeometry` follows that numbering. The end layers that the kernel
support spans (ceil(support/dx) at each end, groups ``left_grip`` and ``right_grip``) move
rigidly at -+v; damage is kept out of the grip zone (group ``grip_zone``), within support + dx of
the innermost driven layer (docs/theory.md, 'Time integration, time step and boundary conditions';
docs/theory_bar_problem.md, 'What a 1D prototype of the pipeline showed').
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from warpsph.core.analysis import PAPER_PEAK_DAMAGE, crossing_time, damage_peaks, damage_summary
from warpsph.core.boundary import NoDamage, PrescribedVelocity
from warpsph.core.model import cell_order
from warpsph.io.output import FRAME_COMPRESSIONS, write_csv
from warpsph.io.params import Material, Numerics, ParameterError, finite_positive, nested, param, plan_steps
from warpsph.core.problem import Problem
from warpsph.core.recorders import GroupHistory, ProfileAtMoment, Recorder
from warpsph.core.scenario import ScenarioBase

# The paper's three bars (section 2.1): particles along x -> layers across.
PAPER_LAYERS = {101: 5, 151: 9, 201: 11}
PROFILE_HEADER = ["x", "damage", "u_x", "v_x", "strain_xx", "stress_xx"]
CENTRE_HEADER = ("t", "strain_xx", "stress_xx", "damage")
PROFILE_AT_LEVEL = "at_0.28"
"""Name of the recorder (run.json key, profile_<name>.csv) of the moment the centre's D first
reaches the paper's 0.28."""
PROFILE_AT_TIME = "at_time"
"""Name of the recorder of the moment --profile-at names."""
PROFILE_AT_DAMAGE = "at_damage"
"""Name of the recorder of the moment the centre's D first reaches --profile-at-damage."""


@dataclass(frozen=True)
class BarParameters:
    """The dynamically pulled strain-softening bar (docs/theory_bar_problem.md, 'The 1D bar and its exact solution')."""

    particles: int = param(151, "particles along x [-] (the paper: 101, 151, 201)", metavar="N")
    layers: int | None = param(None, "particle layers across y and z [-] (default: 5/9/11 for N = 101/151/201, "
                               "else the odd count nearest 10 mm / dx)", metavar="M")
    length: float = param(0.2, "bar length [m], x from -length/2 to +length/2", metavar="METRES")
    velocity: float | None = param(None, "end velocity [m/s], each end pulled outward (default: 0.75 eps_t0 c, "
                                   "111.5 m/s for Table 1; Table 1's 7 m/s stays elastic)", metavar="M_PER_S")
    end_time: float | None = param(None, "simulated time [s] (default: 1.5 L/c with L the half length, 22.2 us)",
                                   metavar="SECONDS")
    frames: int = param(20, "VTU frames after t = 0 [-]", metavar="K")
    frame_compression: str = param("zlib", "the VTU frames' binary data: zlib (compressed, meshio's default) "
                                   "or none (uncompressed: about 1.75 times the bytes, written an order of "
                                   "magnitude faster, which a small run's loop spends most of its time on)",
                                   choices=FRAME_COMPRESSIONS)
    profile_time: float | None = param(None, "also write profile_at_time.csv, the profile at this time [s] (the "
                                       "profile when the centre's D first reaches 0.28 is always written, as "
                                       "profile_at_0.28.csv)", flag="--profile-at", metavar="SECONDS")
    profile_damage: float | None = param(None, "also write profile_at_damage.csv, the profile when the centre's D "
                                         "first reaches this level [-], in (0, 1)", flag="--profile-at-damage",
                                         metavar="D")
    material: Material = nested(Material, "material (defaults: the paper's Table 1)")
    numerics: Numerics = nested(Numerics, "numerics")

    MIN_PARTICLES = 11
    MAX_PARTICLES = 20001
    MIN_LAYERS = 2
    MAX_LAYERS = 401
    MAX_FRAMES = 10000
    MAX_STEPS = 1_000_000
    MIN_SUPPORT_OVER_DX = 1.2
    """Below this the face neighbours sit at q > 0.83 of the support, where W and W' are under
    0.5% of their peak: the correction matrix is near singular and the bar carries no clean wave
    (measured: the plateau strain is 0.15 v/c at support/dx = 1.09, correct from 1.19)."""

    def validate(self) -> None:
        self.material.validate()
        self.numerics.validate()
        if not isinstance(self.particles, int) or not self.MIN_PARTICLES <= self.particles <= self.MAX_PARTICLES:
            raise ParameterError("particles", self.particles,
                                 f"an integer in [{self.MIN_PARTICLES}, {self.MAX_PARTICLES}]")
        if self.layers is not None and (not isinstance(self.layers, int)
                                        or not self.MIN_LAYERS <= self.layers <= self.MAX_LAYERS):
            raise ParameterError("layers", self.layers, f"an integer in [{self.MIN_LAYERS}, {self.MAX_LAYERS}]")
        finite_positive("length", self.length)
        if self.velocity is not None and not (math.isfinite(self.velocity) and 0.0 <= self.velocity < self.material.wave_speed):
            raise ParameterError("velocity", self.velocity,
                                 f"a finite number in [0, c = {self.material.wave_speed:.1f}) m/s")
        if self.end_time is not None:
            finite_positive("end_time", self.end_time)
            longest = self.MAX_STEPS * self.time_step_cfl
            if self.end_time > longest:
                raise ParameterError("end_time", self.end_time,
                                     f"in (0, {longest:.4g}] s (at most {self.MAX_STEPS} time steps of "
                                     f"{self.time_step_cfl:.4g} s)")
        if self.profile_damage is not None and not (isinstance(self.profile_damage, (int, float))
                                                    and 0.0 < self.profile_damage < 1.0):
            raise ParameterError("profile_damage", self.profile_damage, "a damage level in (0, 1)")
        if self.profile_time is not None and not (isinstance(self.profile_time, (int, float))
                                                  and 0.0 < self.profile_time <= self.resolved_end_time):
            raise ParameterError("profile_time", self.profile_time,
                                 f"a time in (0, {self.resolved_end_time:.6g}] s (the end time)")
        if not isinstance(self.frames, int) or not 1 <= self.frames <= self.MAX_FRAMES:
            raise ParameterError("frames", self.frames, f"an integer in [1, {self.MAX_FRAMES}]")
        if self.frames > self.steps:
            raise ParameterError("frames", self.frames, f"an integer in [1, {self.steps}] (the run has {self.steps} "
                                                        "steps)")
        support = self.numerics.support_radius
        if support < self.MIN_SUPPORT_OVER_DX * self.spacing:
            factor = 2.0 if self.numerics.kernel_support == "2h" else 1.0
            raise ParameterError("smoothing_length", self.numerics.smoothing_length,
                                 f">= {self.MIN_SUPPORT_OVER_DX * self.spacing / factor:.4g} m: the support radius "
                                 f"({self.numerics.kernel_support}) must be at least {self.MIN_SUPPORT_OVER_DX} dx "
                                 f"(dx = {self.spacing:.4g} m) for the corrected gradient to see its neighbours")
        if self.driven_layers * 2 + 3 > self.particles:
            raise ParameterError("smoothing_length", self.numerics.smoothing_length,
                                 f"small enough that the {self.driven_layers} driven layers at each end leave free "
                                 f"particles (support/dx <= {(self.particles - 3) // 2})")

    # ---- derived geometry and load -------------------------------------------------------
    @property
    def spacing(self) -> float:
        """Particle spacing dx = length / N [m]; particles sit at cell centres."""
        return self.length / self.particles

    @property
    def resolved_layers(self) -> int:
        """Layers across: the paper's for its three bars, else the odd count nearest 10 mm / dx."""
        if self.layers is not None:
            return self.layers
        if self.particles in PAPER_LAYERS:
            return PAPER_LAYERS[self.particles]
        return max(3, 2 * round((0.01 / self.spacing - 1.0) / 2.0) + 1)

    @property
    def half_length(self) -> float:
        """L [m]."""
        return 0.5 * self.length

    @property
    def resolved_velocity(self) -> float:
        """End velocity v [m/s]."""
        if self.velocity is not None:
            return self.velocity
        return 0.75 * self.material.initial_failure_strain * self.material.wave_speed

    @property
    def resolved_end_time(self) -> float:
        """End time [s]."""
        if self.end_time is not None:
            return self.end_time
        return 1.5 * self.half_length / self.material.wave_speed

    @property
    def driven_layers(self) -> int:
        """Layers driven at each end: as many as the kernel support spans, ceil(support/dx)."""
        return max(1, math.ceil(self.numerics.support_radius / self.spacing - 1e-9))

    @property
    def time_step_cfl(self) -> float:
        """Largest time step allowed, courant * dx / c [s]."""
        return self.numerics.courant * self.spacing / self.material.p_wave_speed

    @property
    def steps(self) -> int:
        """Time steps of the run: the CFL step shortened so that a whole number reaches end_time."""
        return plan_steps(self.resolved_end_time, self.time_step_cfl)[0]

    @property
    def speed_limit(self) -> float:
        """Particle speed [m/s] above which the run is taken as flying apart: ten times the end
        velocity (the exact solution's fastest particles move at 2v), at least 1% of c, at most c/2."""
        c = self.material.wave_speed
        return min(0.5 * c, max(10.0 * self.resolved_velocity, 0.01 * c))

    @property
    def wave_strain(self) -> float:
        """Strain of one incoming step wave, v/c [-]."""
        return self.resolved_velocity / self.material.wave_speed

    def grip_warning(self) -> str | None:
        """A sentence for the user when the damage-free grip zone leaves no room for damage."""
        inner_driven = self.half_length - (self.driven_layers - 0.5) * self.spacing
        free = inner_driven - (self.numerics.support_radius + self.spacing)
        if self.material.damageable and free <= 0.5 * self.spacing:
            return ("the damage-free grip zone (the driven layers plus support + dx) covers the whole bar: "
                    "no damage can form; use more particles or a smaller --h")
        return None

    def load_warning(self) -> str | None:
        """A sentence for the user when the load cannot localise damage at the centre."""
        eps0 = self.wave_strain
        eps_t0 = self.material.initial_failure_strain
        if not self.material.damageable:
            return None
        if 2.0 * eps0 < eps_t0:
            return (f"this load cannot reach the damage threshold: the doubled wave strain at the centre "
                    f"2v/c = {2 * eps0:.3g} is below eps_t0 = {eps_t0:.3g}, so the bar stays elastic "
                    f"(localisation needs v between {0.5 * eps_t0 * self.material.wave_speed:.1f} and "
                    f"{eps_t0 * self.material.wave_speed:.1f} m/s)")
        if eps0 >= eps_t0:
            return (f"the single wave strain v/c = {eps0:.3g} already exceeds eps_t0 = {eps_t0:.3g}: damage "
                    f"starts at the driven ends, not at the centre")
        return None

    def to_dict(self) -> dict:
        """Every parameter as used, defaults resolved, for run.json."""
        from warpsph.io.params import as_record

        out = as_record(self)
        out.update(layers=self.resolved_layers, velocity=self.resolved_velocity, end_time=self.resolved_end_time)
        return out


@dataclass
class BarGeometry:
    """Host-side lattice of the bar."""

    positions: np.ndarray
    """Reference positions X [m], (n, 3)."""
    station: np.ndarray
    """Index of each particle's x station, 0..N-1."""
    station_x: np.ndarray
    """Reference x of each station [m]."""
    groups: dict
    """left_grip, right_grip (driven layers), grip_zone (no damage), centre (the centre station(s):
    the one at x = 0 for odd N, the two nearest for even N)."""

    @property
    def centre_members(self) -> np.ndarray:
        return self.groups["centre"]


def build_geometry(setup: BarParameters, particle_order: str = "cell") -> BarGeometry:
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
    inner_driven_x = half - (driven_layers - 0.5) * dx
    grip = setup.numerics.support_radius + dx
    centre_stations = [n // 2] if n % 2 else [n // 2 - 1, n // 2]
    groups = {
        "left_grip": np.flatnonzero(station < driven_layers),
        "right_grip": np.flatnonzero(station >= n - driven_layers),
        "grip_zone": np.flatnonzero(inner_driven_x - np.abs(positions[:, 0]) <= grip * (1.0 + 1e-6)),
        "centre": np.flatnonzero(np.isin(station, centre_stations)).astype(np.int32),
    }
    return BarGeometry(positions, station, station_x, groups)


def build_problem(setup: BarParameters, particle_order: str = "cell") -> Problem:
    """The bar as a problem: one material, grips pulled at -+v from the first step, a damage-free
    grip zone."""
    geometry = build_geometry(setup, particle_order)
    v = setup.resolved_velocity
    n = geometry.positions.shape[0]
    return Problem(
        positions=geometry.positions, volumes=np.full(n, setup.spacing**3),
        material_id=np.zeros(n, np.int32), materials={"bar": setup.material}, spacing=setup.spacing,
        numerics=setup.numerics, end_time=setup.resolved_end_time, frames=setup.frames, groups=geometry.groups,
        conditions=[PrescribedVelocity("left_grip", (-v, 0.0, 0.0)), PrescribedVelocity("right_grip", (v, 0.0, 0.0)),
                    NoDamage("grip_zone")],
        speed_limit=setup.speed_limit, context=geometry)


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


def moment_summary(geometry: BarGeometry):
    """run.json's entry of a profile at a moment: its time, the centre's damage, zone and peaks."""
    centre_stations = np.unique(geometry.station[geometry.centre_members])

    def summary(t, interpolated, columns) -> dict:
        x, d = columns[0], columns[1]
        return {"time": t, "interpolated": interpolated, "centre_damage": float(d[centre_stations].mean()),
                **zone_record(x, d)}

    return summary


def profile_recorder(geometry: BarGeometry, name: str, dt: float, history: GroupHistory | None = None,
                     level: float | None = None, at: float | None = None) -> ProfileAtMoment:
    """The end profile's columns at the moment the centre's D reaches level, or at the time at [s]."""
    return ProfileAtMoment(name, lambda state, fields: state_profile(geometry, state, fields), PROFILE_HEADER,
                           moment_summary(geometry), dt, history, level=level, at=at)


class BarSummary(Recorder):
    """profile.csv at the end and run.json's "damage": the zone, the centre's final D and the time
    its D first reached 0.28."""

    def __init__(self, geometry: BarGeometry, history: GroupHistory):
        self.geometry, self.history = geometry, history

    def finish(self, sim, outcome, record, out_dir) -> None:
        if outcome.status != "completed":
            return
        columns = state_profile(self.geometry, sim.state, sim.fields)
        if out_dir is not None:
            write_csv(out_dir / "profile.csv", PROFILE_HEADER, columns)
        centre_d = self.history.rows(sim.step)[:, 2]
        record["damage"] = {**zone_record(columns[0], columns[1]), "centre_final": float(centre_d[-1]),
                            "centre_time_to_0.28": crossing_time(self.history.times(sim.step), centre_d,
                                                                 PAPER_PEAK_DAMAGE)}


class Bar(ScenarioBase):
    name = "bar"
    summary = ("Dynamically pulled strain-softening bar (Bazant-Belytschko; the paper's Figs. 4-6): transverse layers "
               "as chosen (5, 9, 11 by default for N = 101, 151, 201), either damage model, updated- or "
               "total-Lagrangian (docs/theory_bar_problem.md).")
    Parameters = BarParameters
    outputs = ("profile.csv", "centre.csv", f"profile_{PROFILE_AT_LEVEL}.csv", f"profile_{PROFILE_AT_TIME}.csv",
               f"profile_{PROFILE_AT_DAMAGE}.csv")

    def build(self, params: BarParameters) -> Problem:
        return build_problem(params)

    def recorders(self, params: BarParameters, problem: Problem, model, sim) -> list:
        geometry = problem.context
        history = GroupHistory(model, geometry.centre_members, sim.steps, sim.dt, "centre", "centre.csv",
                               header=CENTRE_HEADER)
        recorders = [history, profile_recorder(geometry, PROFILE_AT_LEVEL, sim.dt, history, level=PAPER_PEAK_DAMAGE)]
        if params.profile_time is not None:
            recorders.append(profile_recorder(geometry, PROFILE_AT_TIME, sim.dt, at=params.profile_time))
        if params.profile_damage is not None:
            recorders.append(profile_recorder(geometry, PROFILE_AT_DAMAGE, sim.dt, history, level=params.profile_damage))
        return recorders + [BarSummary(geometry, history)]

    def describe(self, params: BarParameters, problem: Problem) -> dict:
        return {
            "wave_speed": params.material.wave_speed,
            "wave_strain": params.wave_strain,
            "driven_layers_each_end": params.driven_layers,
            "damage_free_particles": int(problem.groups["grip_zone"].size),
            "load_warning": params.load_warning(),
            "grip_warning": params.grip_warning(),
        }

    def notes(self, params: BarParameters) -> list[str]:
        return [w for w in (params.load_warning(), params.grip_warning()) if w]

    def headline(self, params: BarParameters, problem: Problem) -> str:
        n = params.numerics
        return (f"bar: {params.particles} x {params.resolved_layers} x {params.resolved_layers} = "
                f"{problem.particle_count} particles, dx = {params.spacing * 1e3:.4g} mm, support = "
                f"{n.support_radius * 1e3:.4g} mm (h = {n.smoothing_length * 1e3:.4g} mm, convention "
                f"{n.kernel_support}), v = {params.resolved_velocity:.4g} m/s, t_end = "
                f"{params.resolved_end_time * 1e6:.4g} us, {n.formulation}")

    def done(self, record: dict) -> str:
        summary = record["damage"]
        if summary["peak_damage"] == 0.0:
            return "no damage"
        return (f"peak damage {summary['peak_damage']:.3f} at x = {summary['peak_x'] * 1e3:.2f} mm, "
                f"width (D > 0.5 peak) {summary['width_half_peak'] * 1e3:.2f} mm")


SCENARIO = Bar()


@dataclass
class BarRun:
    """A bar run held in memory (:func:`simulate_bar`)."""

    state: object
    fields: object
    failure: object
    history_time: np.ndarray
    history: np.ndarray
    """(steps + 1, 3): strain_xx, P_xx [Pa], D of the centre station at each step."""
    energy: np.ndarray
    """(samples, 5) in warpsph.core.recorders.ENERGY_HEADER order."""
    initial_neighbour_count: np.ndarray
    steps: int


def simulate_bar(setup: BarParameters, device, frames: int | None = None, on_frame=None,
                 particle_order: str = "cell"):
    """Run the bar without writing files: (geometry, BarRun). For tests and studies."""
    from warpsph.parallel.driver import simulate
    from warpsph.core.recorders import EnergyBalance

    setup = replace(setup, frames=frames) if frames is not None else setup
    setup.validate()
    done = simulate(SCENARIO, setup, device, on_frame=on_frame, problem=build_problem(setup, particle_order))
    history = done.recorder(GroupHistory)
    step = done.sim.step
    return done.problem.context, BarRun(done.sim.state, done.sim.fields, done.failure, history.times(step),
                                        history.rows(step), done.recorder(EnergyBalance).table,
                                        done.sim.initial_neighbour_count, step)
