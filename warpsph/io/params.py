"""Validated run parameters, in SI units, shared by every scenario.

Two frozen dataclasses: :class:`Material` (one row of the material table; its defaults are the
paper's Table 1) and :class:`Numerics` (the SPH discretisation and its stabilisation). A
scenario's own parameters are a dataclass of the same kind in its module. Each ``validate()``
raises :class:`ParameterError` naming the field, the value and what is allowed.

Fields are declared with :func:`param` (or :func:`nested` for a dataclass inside another): its
help text, with units, is the field's documentation and the text of its command-line flag and
TOML key (:mod:`warpsph.io.flags`), so each default is written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass


def param(default, help: str, flag: str | None = None, metavar: str | None = None, choices=None):
    """A dataclass field whose help text (with units) documents it and becomes its flag's help;
    flag: the command-line flag if not --<name-with-dashes>; choices: the values allowed."""
    return field(default=default, metadata={"help": help, "flag": flag, "metavar": metavar, "choices": choices})


def nested(factory, title: str, prefix: str = "", table: str | None = None, optional: bool = False,
           required=(), fallback: dict | None = None):
    """A dataclass inside another (a material, the numerics); factory makes its default (a class,
    or a function returning an instance). Its flags are its own fields' with ``prefix``
    (``--matrix-youngs-modulus``), its TOML keys sit in ``table`` ([materials.matrix]) or at the top
    level. optional: the field is None unless one of its flags or keys is given; then
    ``required`` (names, or a function of the given names and values that returns them) must be
    among them and ``fallback`` replaces the class defaults of the rest."""
    meta = {"title": title, "prefix": prefix, "table": table, "optional": optional, "required": required,
            "fallback": fallback or {}, "factory": factory}
    if optional:
        return field(default=None, metadata=meta)
    return field(default_factory=factory, metadata=meta)


def as_record(value):
    """A parameters dataclass as plain data for run.json (nested ones as dicts)."""
    if is_dataclass(value):
        return {f.name: as_record(getattr(value, f.name)) for f in fields(value)}
    return value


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


def finite_positive(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise ParameterError(name, value, "a finite number > 0")


DAMAGE_MODELS = ("1", "2", "none")
MATERIAL_KINDS = ("elastic", "rigid")
KERNEL_SUPPORTS = ("h", "2h")
MOMENTUM_FORMS = ("variational", "difference", "symmetric")
FORMULATIONS = ("ulsph", "tlsph")
NONLOCAL_AVERAGES = ("strain", "energy", "none")
HOURGLASS_SEPARATIONS = ("positions", "displacements")


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material with PCW damage; defaults are the paper's Table 1. A rigid one
    (``kind = "rigid"``) has only a density: each connected piece of it moves as one rigid body
    (warpsph.core.bodies), carries no stress and no damage, and does not set the time step."""

    kind: str = param("elastic", "elastic (with the damage law below) or rigid (a rigid body per connected piece; "
                      "only the density counts)", choices=MATERIAL_KINDS)
    youngs_modulus: float = param(70.8e9, "Young's modulus E0 [Pa]", metavar="PA")
    density: float = param(1550.0, "mass density rho0 [kg/m^3]", metavar="KG_PER_M3")
    poisson_ratio: float = param(0.0, "Poisson's ratio nu [-], in (-1, 0.5) (the paper gives none for the bar; "
                                 "0 makes it a clean 1D problem)", metavar="NU")
    damage_model: str = param("1", "damage law: 1: eq. (12a), 2: eq. (12b), none: elastic", choices=DAMAGE_MODELS)
    initial_failure_strain: float = param(0.022, "eps_t0, the strain at which damage starts [-]", metavar="EPS")
    critical_failure_strain: float = param(0.060, "eps_tu, the strain at which the stress reaches zero [-]",
                                           metavar="EPS")

    def validate(self) -> None:
        if self.kind not in MATERIAL_KINDS:
            raise ParameterError("kind", self.kind, f"one of {MATERIAL_KINDS}")
        finite_positive("density", self.density)
        if self.rigid:
            return
        finite_positive("youngs_modulus", self.youngs_modulus)
        if not (isinstance(self.poisson_ratio, (int, float)) and math.isfinite(self.poisson_ratio)
                and -1.0 < self.poisson_ratio < 0.5):
            raise ParameterError("poisson_ratio", self.poisson_ratio, "in (-1, 0.5)")
        if self.damage_model not in DAMAGE_MODELS:
            raise ParameterError("damage_model", self.damage_model, f"one of {DAMAGE_MODELS}")
        finite_positive("initial_failure_strain", self.initial_failure_strain)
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
        """Bar wave speed sqrt(E0/rho0) [m/s]: long waves in a bar with free sides (docs/theory_bar_problem.md, 'The 1D bar
        and its exact solution')."""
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

    @property
    def damageable(self) -> bool:
        """True if the material has a damage law."""
        return self.damage_model != "none" and not self.rigid

    @property
    def rigid(self) -> bool:
        """True for a rigid material (no stress, no damage, no wave speed)."""
        return self.kind == "rigid"


@dataclass(frozen=True)
class Numerics:
    """SPH discretisation and stabilisation. Defaults follow docs/theory_bar_problem.md section 7."""

    smoothing_length: float = param(2.5e-3, "smoothing length h of eq. (4) [m]", flag="--h", metavar="METRES")
    kernel_support: str = param("h", "support radius: h (eq. 4 as written) or 2h (the reference study's convention)",
                                choices=KERNEL_SUPPORTS)
    courant: float = param(0.2, "Courant number C: dt = C dx / c_p, c_p the fastest material's P-wave speed [-]")
    viscosity_alpha: float = param(0.5, "linear artificial viscosity alpha on approaching and separating pairs "
                                   "[-] (0: off)", flag="--viscosity")
    hourglass: float = param(1.0, "hourglass-control strength gamma (Ganzenmueller 2015, kernels.momentum) [-] "
                             "(0: off)")
    xsph: float = param(0.5, "XSPH coefficient eps_X [-] (0: off)")
    momentum_form: str = param("variational", "momentum balance form: variational (energy-consistent, conserves "
                               "momentum), difference or symmetric (docs/theory.md, 'The momentum "
                               "balance')", choices=MOMENTUM_FORMS)
    formulation: str = param("ulsph", "ulsph: updated-Lagrangian (the paper's: neighbours and gradients in the "
                             "current configuration); tlsph: total-Lagrangian (the reference study's: those of the "
                             "reference configuration, computed once)", choices=FORMULATIONS)
    nonlocal_average: str = param("strain", "what eq. (8)'s kernel average acts on: strain (the tensile equivalent "
                                  "strain), energy (the energy release Y of eq. 8c, as the paper writes it) or none "
                                  "(local damage)", flag="--nonlocal", choices=NONLOCAL_AVERAGES)
    smooth_stress: bool = param(False, "eq. (8b): replace each particle's stress by its Shepard-normalised kernel "
                                "average before the momentum balance uses it")
    hourglass_separation: str = param("positions", "the hourglass control's pair mismatch from the particles' "
                                      "positions (the bar's) or from their displacements (free of the float32 "
                                      "rounding of large coordinates, which at small strain rivals the strain: "
                                      "kernels.momentum)", choices=HOURGLASS_SEPARATIONS)

    def validate(self) -> None:
        finite_positive("smoothing_length", self.smoothing_length)
        if self.kernel_support not in KERNEL_SUPPORTS:
            raise ParameterError("kernel_support", self.kernel_support, f"one of {KERNEL_SUPPORTS}")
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
        if self.hourglass_separation not in HOURGLASS_SEPARATIONS:
            raise ParameterError("hourglass_separation", self.hourglass_separation, f"one of {HOURGLASS_SEPARATIONS}")
        if not isinstance(self.smooth_stress, bool):
            raise ParameterError("smooth_stress", self.smooth_stress, "true or false")
        if self.formulation == "tlsph" and self.momentum_form != "variational":
            raise ParameterError("momentum_form", self.momentum_form,
                                 "'variational' with --formulation tlsph (the other forms are updated-Lagrangian)")

    @property
    def support_radius(self) -> float:
        """Radius of the kernel support [m]: h or 2h by the chosen convention."""
        return self.smoothing_length * (2.0 if self.kernel_support == "2h" else 1.0)


def read_toml(path, name: str) -> dict:
    """A TOML file's contents; ParameterError named ``name`` if it cannot be read or parsed."""
    import tomllib
    from pathlib import Path

    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ParameterError(name, str(path), f"a readable TOML file ({error.strerror or error})")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ParameterError(name, str(path), f"valid TOML ({error})")
