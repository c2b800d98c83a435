"""Validated run parameters, in SI units.

Three frozen dataclasses, one per concern: :class:`Material` (Table 1 of the paper),
:class:`Numerics` (the SPH discretisation and its stabilisation) and :class:`BarSetup` (the
strain-softening bar: geometry, load, output). Each ``validate()`` raises
:class:`ParameterError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

# The paper's three bars (section 2.1): particles along x -> layers across.
PAPER_LAYERS = {101: 5, 151: 9, 201: 11}


def plan_steps(end_time: float, max_time_step: float) -> tuple[int, float]:
    """Steps and time step [s]: the CFL step shortened so that a whole number reaches end_time."""
    steps = max(1, math.ceil(end_time / max_time_step - 1e-9))
    return steps, end_time / steps


class ParameterError(ValueError):
    """A parameter outside its allowed range; the message is meant for the user as it is."""

    def __init__(self, name: str, value, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} must be {allowed} (got {value!r})")


def _finite_positive(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise ParameterError(name, value, "a finite number > 0")


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material with PCW damage; defaults are the paper's Table 1."""

    youngs_modulus: float = 70.8e9
    """Young's modulus E0 of the undamaged material [Pa]."""
    density: float = 1550.0
    """Reference mass density rho0 [kg/m^3]."""
    poisson_ratio: float = 0.0
    """Poisson's ratio nu [-]; the paper gives none, 0 makes the 3D bar a clean 1D problem."""
    initial_failure_strain: float = 0.022
    """eps_t0: strain at which damage starts [-]."""
    critical_failure_strain: float = 0.060
    """eps_tu: strain at which the softening stress reaches zero [-]."""

    def validate(self) -> None:
        _finite_positive("youngs_modulus", self.youngs_modulus)
        _finite_positive("density", self.density)
        if not (math.isfinite(self.poisson_ratio) and -1.0 < self.poisson_ratio < 0.5):
            raise ParameterError("poisson_ratio", self.poisson_ratio, "in (-1, 0.5)")
        _finite_positive("initial_failure_strain", self.initial_failure_strain)
        if not (math.isfinite(self.critical_failure_strain)
                and self.critical_failure_strain > self.initial_failure_strain):
            raise ParameterError("critical_failure_strain", self.critical_failure_strain,
                                 f"> initial_failure_strain = {self.initial_failure_strain}")

    @property
    def constrained_modulus(self) -> float:
        """Modulus of uniaxial strain E(1-nu)/((1+nu)(1-2nu)) [Pa]; equals E0 at nu = 0."""
        nu = self.poisson_ratio
        return self.youngs_modulus * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def wave_speed(self) -> float:
        """Bar wave speed sqrt(E0/rho0) [m/s]: long waves in a bar with free sides (BAR.md 6)."""
        return math.sqrt(self.youngs_modulus / self.density)

    @property
    def p_wave_speed(self) -> float:
        """Dilatational wave speed sqrt(M/rho0) [m/s], the fastest signal: sets the time step.
        Equal to the bar wave speed at nu = 0."""
        return math.sqrt(self.constrained_modulus / self.density)

    @property
    def lame_lambda(self) -> float:
        """First Lame constant [Pa]."""
        nu = self.poisson_ratio
        return self.youngs_modulus * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def shear_modulus(self) -> float:
        """Shear modulus mu [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


DAMAGE_MODELS = ("1", "2", "none")
KERNEL_SUPPORTS = ("h", "2h")
MOMENTUM_FORMS = ("variational", "difference", "symmetric")
FORMULATIONS = ("ulsph", "tlsph")
NONLOCAL_AVERAGES = ("strain", "energy", "none")


@dataclass(frozen=True)
class Numerics:
    """SPH discretisation and stabilisation. Defaults follow BAR.md section 7."""

    smoothing_length: float = 2.5e-3
    """h of the paper's eq. (4) [m]."""
    kernel_support: str = "h"
    """Support radius convention: 'h' (eq. 4 as written) or '2h' (the reference study's)."""
    damage_model: str = "1"
    """'1': eq. (12a), '2': eq. (12b), 'none': purely elastic."""
    courant: float = 0.2
    """Time step dt = courant * dx / c [-]."""
    viscosity_alpha: float = 0.5
    """Linear artificial viscosity on approaching and separating pairs [-]; 0 switches it off."""
    hourglass: float = 1.0
    """Hourglass-control strength gamma (Ganzenmueller 2015, see kernels.momentum) [-]; 0: off."""
    xsph: float = 0.5
    """XSPH coefficient eps_X [-]; 0 switches it off."""
    formulation: str = "ulsph"
    """'ulsph': updated-Lagrangian (the paper's normalised-corrected SPH: neighbours and gradients in
    the current configuration, rebuilt every step); 'tlsph': total-Lagrangian (the reference
    study's: neighbours, volumes and gradients of the reference configuration, computed once)."""
    momentum_form: str = "variational"
    """'variational' (energy-consistent, conserves momentum), 'difference' or 'symmetric' (BAR.md 3.7)."""
    nonlocal_average: str = "strain"
    """What eq. (8)'s kernel average acts on (kernels.damage): 'strain', the tensile equivalent
    strain; 'energy', the energy release Y of eq. (8c) as the paper writes it; 'none', nothing
    (local damage)."""
    smooth_stress: bool = False
    """Eq. (8b): replace each particle's stress by its Shepard-normalised kernel average before the
    momentum balance uses it."""

    def validate(self) -> None:
        _finite_positive("h", self.smoothing_length)
        if self.kernel_support not in KERNEL_SUPPORTS:
            raise ParameterError("kernel_support", self.kernel_support, f"one of {KERNEL_SUPPORTS}")
        if self.damage_model not in DAMAGE_MODELS:
            raise ParameterError("damage_model", self.damage_model, f"one of {DAMAGE_MODELS}")
        if not (math.isfinite(self.courant) and 0.0 < self.courant <= 1.0):
            raise ParameterError("courant", self.courant, "in (0, 1]")
        if not (math.isfinite(self.viscosity_alpha) and 0.0 <= self.viscosity_alpha <= 10.0):
            raise ParameterError("viscosity_alpha", self.viscosity_alpha, "in [0, 10]")
        if not (math.isfinite(self.hourglass) and 0.0 <= self.hourglass <= 100.0):
            raise ParameterError("hourglass", self.hourglass, "in [0, 100]")
        if not (math.isfinite(self.xsph) and 0.0 <= self.xsph <= 1.0):
            raise ParameterError("xsph", self.xsph, "in [0, 1]")
        if self.momentum_form not in MOMENTUM_FORMS:
            raise ParameterError("momentum_form", self.momentum_form, f"one of {MOMENTUM_FORMS}")
        if self.formulation not in FORMULATIONS:
            raise ParameterError("formulation", self.formulation, f"one of {FORMULATIONS}")
        if self.nonlocal_average not in NONLOCAL_AVERAGES:
            raise ParameterError("nonlocal_average", self.nonlocal_average, f"one of {NONLOCAL_AVERAGES}")
        if not isinstance(self.smooth_stress, bool):
            raise ParameterError("smooth_stress", self.smooth_stress, "true or false")
        if self.formulation == "tlsph" and self.momentum_form != "variational":
            raise ParameterError("momentum_form", self.momentum_form,
                                 "'variational' with --formulation tlsph (the other forms are updated-Lagrangian)")

    @property
    def support_radius(self) -> float:
        """Radius of the kernel support [m]: h or 2h by the chosen convention."""
        return self.smoothing_length * (2.0 if self.kernel_support == "2h" else 1.0)


@dataclass(frozen=True)
class BarSetup:
    """The dynamically pulled strain-softening bar (BAR.md section 1)."""

    particles: int = 151
    """Particles along x [-]."""
    layers: int | None = None
    """Particle layers across (y and z) [-]; None: 5/9/11 for N = 101/151/201, else ~10 mm."""
    length: float = 0.2
    """Bar length, x from -length/2 to +length/2 [m]."""
    velocity: float | None = None
    """End velocity [m/s], each end pulled outward; None: 0.75 * eps_t0 * c (BAR.md 5)."""
    end_time: float | None = None
    """Simulated time [s]; None: 1.5 L/c with L the half length."""
    frames: int = 20
    """Output frames after t = 0 [-]."""
    profile_time: float | None = None
    """Also record the profile at this time [s] (profile_at_time.csv); None: only at the end and
    when the centre's D first reaches 0.28."""
    material: Material = field(default_factory=Material)
    numerics: Numerics = field(default_factory=Numerics)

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
        _finite_positive("length", self.length)
        if self.velocity is not None and not (math.isfinite(self.velocity) and 0.0 <= self.velocity < self.material.wave_speed):
            raise ParameterError("velocity", self.velocity,
                                 f"a finite number in [0, c = {self.material.wave_speed:.1f}) m/s")
        if self.end_time is not None:
            _finite_positive("end_time", self.end_time)
            longest = self.MAX_STEPS * self.time_step_cfl
            if self.end_time > longest:
                raise ParameterError("end_time", self.end_time,
                                     f"in (0, {longest:.4g}] s (at most {self.MAX_STEPS} time steps of {self.time_step_cfl:.4g} s)")
        if self.profile_time is not None and not (isinstance(self.profile_time, (int, float))
                                                  and 0.0 < self.profile_time <= self.resolved_end_time):
            raise ParameterError("profile_time", self.profile_time,
                                 f"a time in (0, {self.resolved_end_time:.6g}] s (the end time)")
        if not isinstance(self.frames, int) or not 1 <= self.frames <= self.MAX_FRAMES:
            raise ParameterError("frames", self.frames, f"an integer in [1, {self.MAX_FRAMES}]")
        if self.frames > self.steps:
            raise ParameterError("frames", self.frames, f"an integer in [1, {self.steps}] (the run has {self.steps} steps)")
        support = self.numerics.support_radius
        if support < self.MIN_SUPPORT_OVER_DX * self.spacing:
            factor = 2.0 if self.numerics.kernel_support == "2h" else 1.0
            raise ParameterError("h", self.numerics.smoothing_length,
                                 f">= {self.MIN_SUPPORT_OVER_DX * self.spacing / factor:.4g} m: the support radius "
                                 f"({self.numerics.kernel_support}) must be at least {self.MIN_SUPPORT_OVER_DX} dx "
                                 f"(dx = {self.spacing:.4g} m) for the corrected gradient to see its neighbours")
        if self.driven_layers * 2 + 3 > self.particles:
            raise ParameterError("h", self.numerics.smoothing_length,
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
        if self.numerics.damage_model != "none" and free <= 0.5 * self.spacing:
            return ("the damage-free grip zone (the driven layers plus support + dx) covers the whole bar: "
                    "no damage can form; use more particles or a smaller --h")
        return None

    def load_warning(self) -> str | None:
        """A sentence for the user when the load cannot localise damage at the centre."""
        eps0 = self.wave_strain
        eps_t0 = self.material.initial_failure_strain
        if self.numerics.damage_model == "none":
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
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("material", "numerics")}
        out.update(layers=self.resolved_layers, velocity=self.resolved_velocity, end_time=self.resolved_end_time)
        out["material"] = {f.name: getattr(self.material, f.name) for f in fields(self.material)}
        out["numerics"] = {f.name: getattr(self.numerics, f.name) for f in fields(self.numerics)}
        return out
