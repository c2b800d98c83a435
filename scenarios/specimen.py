"""A voxel specimen in uniaxial tension or compression: a box, a box with a spherical pore, or a
box with a spherical inclusion of a second material (the first step towards the pore-scale clay
rock of the paper's aim).

A cube of N^3 voxels of spacing dx, one particle per voxel centre, x, y, z from -L/2 to +L/2
(L = N dx). ``--generate cavity`` removes the voxels whose centres lie within R of the centre;
``--generate inclusion`` gives them the inclusion's material. The grips are the layers the kernel
support spans (ceil(support/dx)) at the two faces normal to the loading axis: the specimen is cut
at the innermost of them, which moves along the axis only, at -+v after a half-cosine ramp, and is
free across it (frictionless grips: uniaxial stress in a homogeneous box); the layers beyond are
its mirror image (kernels/mirror_grips.py). The other four faces are free. Damage is kept out of the grips and
within support + dx of them, as for the bar.

Defaults: the synthetic COx-like clay matrix of docs/theory_specimens.md, 'Phase data of the clay rock' (E = 5 GPa, nu =
0.3,
rho = 2350 kg/m^3, eps_t0 = 3e-4, i.e. a tensile strength of 1.5 MPa; eps_tu = 10 eps_t0), a
choice, not data. The inclusion's material has no default: which mineral it is (quartz, calcite,
pyrite, docs/theory_specimens.md's table) is the user's choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from warpsph.core.boundary import MirrorImage, NoDamage, PrescribedDisplacement, PrescribedVelocity, grip_groups
from warpsph.core.model import cell_order
from warpsph.io.output import FRAME_COMPRESSIONS
from warpsph.io.params import Material, Numerics, ParameterError, finite_positive, nested, param
from warpsph.core.problem import Problem
from warpsph.core.recorders import Recorder
from warpsph.core.response import DamageOnset, UniaxialResponse
from warpsph.core.relaxation import RelaxationMonitor, RelaxationRule
from warpsph.core.scenario import ScenarioBase
from warpsph.core.voxel_specimen import MicrostructureParameters, voxel_geometry

CLAY_MATRIX = Material(youngs_modulus=5.0e9, density=2350.0, poisson_ratio=0.3, damage_model="1",
                       initial_failure_strain=3.0e-4, critical_failure_strain=3.0e-3)
GENERATORS = ("box", "cavity", "inclusion", "grains")
LOADINGS = ("tension", "compression")
AXES = ("x", "y", "z")
BOUNDARIES = ("grips", "exact")


@dataclass(frozen=True)
class SpecimenParameters:
    """A voxel box in uniaxial tension or compression, with an optional centred sphere."""

    generate: str = param("box", "the specimen: box (no feature), cavity (a centred spherical pore of radius R), "
                          "inclusion (a centred sphere of the inclusion material) or grains (random quartz and "
                          "calcite grains and pores in the clay, warpsph.io.microstructure); --image reads one instead",
                          choices=GENERATORS)
    spacing: float = param(1.0e-6, "particle spacing dx, one particle per voxel [m]", metavar="METRES")
    edge: float | None = param(None, "box edge L [m], a whole number of voxels (default: 24 voxels, 64 with "
                               "--generate grains)", metavar="METRES")
    edge_voxels: int | None = param(None, "box edge in voxels [-] (instead of --edge)", metavar="N")
    radius: float | None = param(None, "sphere radius R [m] (default: a quarter of the edge)", metavar="METRES")
    radius_voxels: float | None = param(None, "sphere radius in voxels [-] (instead of --radius)", metavar="R")
    axis: str = param("x", "loading axis", choices=AXES)
    loading: str = param("tension", "tension (grips pulled apart) or compression (pushed together)",
                         choices=LOADINGS)
    boundary: str = param("grips", "grips: the specimen is cut at the innermost of the support-thick layers of "
                          "the two faces normal to the axis, held there along the axis and free across it "
                          "(frictionless), the layers beyond its mirror image, the other faces free; exact: the "
                          "outer layers of every face are held at the closed-form displacement of the sphere in an "
                          "infinite body under the remote stress (docs/theory_specimens.md, 'Closed forms: one "
                          "ansatz for the pore and the bonded spheres'), which removes the finite-size error",
                          choices=BOUNDARIES)
    remote_stress: float | None = param(None, "remote uniaxial stress S of --boundary exact [Pa] (default: a quarter "
                                        "of the matrix's E eps_t0, elastic even at a pore's 2 S)", metavar="PA")
    end_strain: float = param(1.0e-3, "nominal strain at the end: change of the grips' separation over the gauge "
                              "length between the innermost grip layers [-]",
                              metavar="EPS")
    strain_rate: float | None = param(None, "nominal strain rate [1/s] (default: the end strain in 40 transits of "
                                      "the matrix P wave across the box)", metavar="PER_S")
    ramp_transits: float = param(2.0, "the grips' velocity rises from 0 as a half-cosine, (1 - cos(pi t / T)) / 2, "
                                 "over this many P-wave transits of the box [-]", metavar="K")
    relax: bool = param(False, "dynamic relaxation: mass-proportional damping (--damping-factor times the box's "
                        "critical value) and a stop once kinetic over elastic energy falls below --relax-tolerance "
                        "after the ramp")
    relax_tolerance: float = param(1e-6, "kinetic over elastic energy under which a relaxed run is at rest [-]",
                                   metavar="RATIO")
    relax_force_tolerance: float = param(1e-3, "out-of-balance force over the boundary's reaction under which a "
                                         "relaxed run is in equilibrium; it stops once both hold [-]",
                                         metavar="RATIO")
    damping_factor: float = param(1.0, "damping of --relax as a multiple of 2 pi c_s / L, the critical value of "
                                  "the box's lowest mode [-]", metavar="F")
    hold_transits: float = param(40.0, "--boundary exact: P-wave transits of the box the load is held for after "
                                 "the ramp (a relaxed run stops earlier) [-]", metavar="K")
    frames: int = param(10, "VTU frames after t = 0 [-]", metavar="K")
    frame_compression: str = param("zlib", "the VTU frames' binary data: zlib (compressed, meshio's default) "
                                   "or none (uncompressed: about 1.75 times the bytes, written an order of "
                                   "magnitude faster, which a small run's loop spends most of its time on)",
                                   choices=FRAME_COMPRESSIONS)
    matrix: Material = nested(lambda: CLAY_MATRIX, "matrix material (default: synthetic COx-like clay, "
                              "docs/theory_specimens.md, 'Phase data of the clay rock'; TOML table [materials.matrix])",
                              prefix="matrix-", table="materials.matrix")
    inclusion: Material | None = nested(Material, "inclusion material (--generate inclusion needs its Young's "
                                        "modulus, Poisson's ratio and density; damage model default none; TOML "
                                        "table [materials.inclusion])", prefix="inclusion-",
                                        table="materials.inclusion", optional=True,
                                        required=lambda given: ("density",) if given.get("kind") == "rigid"
                                        else ("youngs_modulus", "poisson_ratio", "density"),
                                        fallback={"damage_model": "none"})
    microstructure: MicrostructureParameters = nested(MicrostructureParameters, "voxel image or generated grains "
                                                      "(materials from --phases)")
    numerics: Numerics = nested(lambda: SpecimenParameters.numerics_default(),
                                "numerics (default support: 1.9 dx at the default dx, the paper's 151-particle bar's "
                                "ratio; the hourglass mismatch from displacements: a specimen's strains are small)")

    GRAINS_EDGE_VOXELS = 64
    """Default edge of --generate grains [voxels]: at 1 um, the smallest box whose default radii are
    the unscaled 5-25 um (warpsph.io.microstructure.default_radius_range)."""
    MIN_EDGE_VOXELS = 6
    MAX_EDGE_VOXELS = 400
    MIN_RADIUS_VOXELS = 2.0
    LOADING_TRANSITS = 40.0
    """Default loading: the end strain in this many P-wave transits of the box, slow enough that the
    kinetic energy stays under 1% of the elastic up to the peak stress (the quasi-static check of
    warpsph.core.response); at 20 a 16^3 clay box carried 1.4%, a 20^3 box with a pore 1.4%."""
    MIN_SUPPORT_OVER_DX = 1.2
    """As for the bar: below it the corrected gradient has too few neighbours."""

    def validate(self) -> None:
        if self.voxel_mode:
            self._validate_voxel_mode()
        for name, material in (("matrix", self.matrix), ("inclusion", self.inclusion)):
            if material is not None:
                try:
                    material.validate()
                except ParameterError as error:
                    raise ParameterError(f"{name}.{error.name}", error.value, error.allowed) from None
        self.resolved_numerics.validate()
        finite_positive("spacing", self.spacing)
        self._validate_sizes()
        if self.generate == "grains":
            self.microstructure.validate_grains(self.dx, self.voxels)
        if self.generate == "inclusion" and self.inclusion is None:
            raise ParameterError("generate", self.generate, "'box' or 'cavity' unless the inclusion's material is "
                                 "given ([materials.inclusion] in --config, or --inclusion-youngs-modulus, "
                                 "--inclusion-poisson-ratio and --inclusion-density)")
        finite_positive("end_strain", self.end_strain)
        if self.end_strain >= 0.5:
            raise ParameterError("end_strain", self.end_strain, "in (0, 0.5)")
        if self.strain_rate is not None:
            finite_positive("strain_rate", self.strain_rate)
        if not (math.isfinite(self.ramp_transits) and 0.0 <= self.ramp_transits <= 1000.0):
            raise ParameterError("ramp_transits", self.ramp_transits, "in [0, 1000]")
        if self.remote_stress is not None:
            if self.boundary != "exact":
                raise ParameterError("remote_stress", self.remote_stress, "left out unless --boundary exact")
            if not (isinstance(self.remote_stress, (int, float)) and math.isfinite(self.remote_stress)
                    and self.remote_stress != 0.0):
                raise ParameterError("remote_stress", self.remote_stress, "a finite, non-zero stress (negative: "
                                     "compression)")
        if not (math.isfinite(self.relax_tolerance) and 0.0 < self.relax_tolerance < 1.0):
            raise ParameterError("relax_tolerance", self.relax_tolerance, "in (0, 1)")
        if not (math.isfinite(self.relax_force_tolerance) and 0.0 < self.relax_force_tolerance < 1.0):
            raise ParameterError("relax_force_tolerance", self.relax_force_tolerance, "in (0, 1)")
        if not (math.isfinite(self.damping_factor) and 0.0 < self.damping_factor <= 100.0):
            raise ParameterError("damping_factor", self.damping_factor, "in (0, 100]")
        if not (math.isfinite(self.hold_transits) and 0.0 < self.hold_transits <= 10000.0):
            raise ParameterError("hold_transits", self.hold_transits, "in (0, 10000]")
        if not isinstance(self.frames, int) or not 1 <= self.frames <= 10000:
            raise ParameterError("frames", self.frames, "an integer in [1, 10000]")

    def _validate_voxel_mode(self) -> None:
        micro = self.microstructure
        micro.validate(generated=self.generate == "grains")
        if self.generate not in ("box", "grains"):
            raise ParameterError("generate", self.generate, "'box' (the default) or left out with --image")
        if self.boundary != "grips":
            raise ParameterError("boundary", self.boundary, "'grips' for an image or generated grains (no closed form)")
        if self.matrix != CLAY_MATRIX or self.inclusion is not None:
            raise ParameterError("matrix", "given", "left out with --image or --generate grains: --phases gives the "
                                 "materials")
        if self.numerics.smoothing_length != SpecimenParameters.numerics_default().smoothing_length:
            raise ParameterError("smoothing_length", self.numerics.smoothing_length,
                                 "left at its default with --image or --generate grains (--support-voxels sets it)")

    @staticmethod
    def numerics_default() -> Numerics:
        return Numerics(smoothing_length=1.9e-6, hourglass_separation="displacements")

    @property
    def voxel_mode(self) -> bool:
        """The specimen's labels come from an image or the grain generator."""
        return self.microstructure.image is not None or self.generate == "grains"

    @property
    def dx(self) -> float:
        """Particle spacing [m]: the voxel size of an image or grains if given, else --spacing."""
        voxel = self.microstructure.voxel_size
        return voxel if voxel is not None and self.voxel_mode else self.spacing

    @property
    def resolved_numerics(self) -> Numerics:
        """The numerics, h from --support-voxels for an image or grains."""
        if not self.voxel_mode:
            return self.numerics
        return replace(self.numerics, smoothing_length=self.microstructure.support_voxels * self.dx,
                       kernel_support="h")

    def _validate_sizes(self) -> None:
        dx = self.dx
        if self.microstructure.image is not None:
            for name in ("edge", "edge_voxels", "radius", "radius_voxels"):
                if getattr(self, name) is not None:
                    raise ParameterError(name, getattr(self, name), "left out with --image (the image sets the size)")
            return
        if self.edge is not None and self.edge_voxels is not None:
            raise ParameterError("edge_voxels", self.edge_voxels, "left out when --edge is given (one size, not two)")
        if self.edge is not None:
            finite_positive("edge", self.edge)
            if abs(self.edge / dx - round(self.edge / dx)) > 1e-6 * self.edge / dx:
                raise ParameterError("edge", self.edge, f"a whole number of voxels of dx = {dx:.4g} m "
                                     f"({self.edge / dx:.4g} voxels)")
        voxels = self.voxels
        if not isinstance(voxels, int) or not self.MIN_EDGE_VOXELS <= voxels <= self.MAX_EDGE_VOXELS:
            name, value = ("edge", self.edge) if self.edge is not None else ("edge_voxels", self.edge_voxels)
            raise ParameterError(name, value, f"{self.MIN_EDGE_VOXELS} to {self.MAX_EDGE_VOXELS} voxels of dx = "
                                 f"{dx:.4g} m")
        support = self.resolved_numerics.support_radius
        if not self.MIN_SUPPORT_OVER_DX * dx <= support <= 0.25 * voxels * dx:
            raise ParameterError("smoothing_length", self.numerics.smoothing_length,
                                 f"such that the support radius ({self.numerics.kernel_support}) is in "
                                 f"[{self.MIN_SUPPORT_OVER_DX} dx, L/4] = [{self.MIN_SUPPORT_OVER_DX * dx:.4g}, "
                                 f"{0.25 * voxels * dx:.4g}] m")
        if self.radius is not None and self.radius_voxels is not None:
            raise ParameterError("radius_voxels", self.radius_voxels, "left out when --radius is given")
        given = self.radius if self.radius is not None else self.radius_voxels
        name = "radius" if self.radius is not None else "radius_voxels"
        if self.generate in ("box", "grains"):
            if given is not None:
                raise ParameterError(name, given, f"left out with --generate {self.generate} (no centred sphere)")
            return
        scale = 1.0 if name == "radius" else dx
        low, high = self.MIN_RADIUS_VOXELS * dx, 0.5 * voxels * dx - (self.grip_layers + 1) * dx
        if given is not None and not (isinstance(given, (int, float)) and math.isfinite(given)
                                      and low <= given * scale <= high):
            bounds = (low, high) if name == "radius" else (low / dx, high / dx)
            raise ParameterError(name, given, f"in [{bounds[0]:.4g}, {bounds[1]:.4g}] "
                                              f"{'m' if scale == 1 else 'voxels'}: "
                                 f"at least {self.MIN_RADIUS_VOXELS:g} spacings, and clear of the grips "
                                 f"(L/2 - {self.grip_layers + 1} dx)")
        if high < low:
            raise ParameterError(name, given, f"possible: a box of {voxels} voxels has no room for a sphere of "
                                 f"{self.MIN_RADIUS_VOXELS:g} spacings clear of its grips")

    # ---- derived --------------------------------------------------------------------------
    @property
    def voxels(self) -> int:
        """Box edge in voxels [-]."""
        if self.edge is not None:
            return int(round(self.edge / self.dx))
        if self.edge_voxels is not None:
            return self.edge_voxels
        return self.GRAINS_EDGE_VOXELS if self.generate == "grains" else 24

    @property
    def edge_length(self) -> float:
        """L = N dx [m]."""
        return self.voxels * self.dx

    @property
    def sphere_radius(self) -> float:
        """R [m] (0 for a plain box or grains)."""
        if self.generate in ("box", "grains"):
            return 0.0
        if self.radius is not None:
            return self.radius
        if self.radius_voxels is not None:
            return self.radius_voxels * self.dx
        return 0.25 * self.edge_length

    @property
    def grip_layers(self) -> int:
        """Layers gripped at each loaded face: as many as the kernel support spans."""
        return max(1, math.ceil(self.resolved_numerics.support_radius / self.dx - 1e-9))

    def plan(self, length: float | None = None, matrix: Material | None = None) -> "LoadPlan":
        """The loading's timing for a box of ``length`` along the axis [m] (default: the cube's edge)
        with ``matrix`` as its matrix (default: --matrix-*)."""
        return LoadPlan(self, self.edge_length if length is None else length, matrix or self.matrix)

    @property
    def gauge_length(self) -> float:
        return self.plan().gauge_length

    @property
    def transit_time(self) -> float:
        return self.plan().transit_time

    @property
    def resolved_strain_rate(self) -> float:
        return self.plan().resolved_strain_rate

    @property
    def ramp_time(self) -> float:
        return self.plan().ramp_time

    @property
    def end_time(self) -> float:
        return self.plan().end_time

    @property
    def damping(self) -> float:
        return self.plan().damping

    @property
    def grip_speed(self) -> float:
        return self.plan().grip_speed

    @property
    def resolved_remote_stress(self) -> float:
        """S of --boundary exact [Pa]."""
        if self.remote_stress is not None:
            return self.remote_stress
        return 0.25 * self.matrix.youngs_modulus * self.matrix.initial_failure_strain


@dataclass(frozen=True)
class LoadPlan:
    """The grips' timing and speed for a box of ``length`` along the loading axis, grips included,
    whose matrix is ``matrix_material`` (the cube of the built-in shapes, or an image's box)."""

    params: SpecimenParameters
    length: float
    """Box length along the loading axis [m]."""
    matrix_material: Material

    @property
    def gauge_length(self) -> float:
        """Distance between the innermost grip layers, L - 2 (grip layers - 1/2) dx [m]: the grips are
        rigid along the axis, so the strain is what stretches this length."""
        return self.length - 2.0 * (self.params.grip_layers - 0.5) * self.params.dx

    @property
    def transit_time(self) -> float:
        """L / c_p of the matrix [s]."""
        return self.length / self.matrix_material.p_wave_speed

    @property
    def resolved_strain_rate(self) -> float:
        """Nominal strain rate [1/s]."""
        if self.params.strain_rate is not None:
            return self.params.strain_rate
        return self.params.end_strain / (self.params.LOADING_TRANSITS * self.transit_time)

    @property
    def ramp_time(self) -> float:
        return self.params.ramp_transits * self.transit_time

    @property
    def end_time(self) -> float:
        """Grips: the end strain is reached then (the ramp costs half its duration); exact: the ramp
        and the hold [s]."""
        if self.params.boundary == "exact":
            return self.ramp_time + self.params.hold_transits * self.transit_time
        return self.params.end_strain / self.resolved_strain_rate + 0.5 * self.ramp_time

    @property
    def damping(self) -> float:
        """Mass-proportional damping [1/s]: 0 unless --relax."""
        if not self.params.relax:
            return 0.0
        from warpsph.core.relaxation import critical_damping

        return self.params.damping_factor * critical_damping(self.length, math.sqrt(self.matrix_material.shear_modulus /
                                                                                   self.matrix_material.density))

    @property
    def grip_speed(self) -> float:
        """Each grip's speed after the ramp, rate x gauge length / 2 [m/s]."""
        return 0.5 * self.resolved_strain_rate * self.gauge_length


@dataclass
class SpecimenGeometry:
    positions: np.ndarray
    material_id: np.ndarray
    groups: dict
    removed: int
    """Voxels removed for the pore."""
    equivalent_radius: float
    """Radius of the sphere of the pore's (or the inclusion's) voxel volume [m] (0 for a box)."""
    plan: LoadPlan = None
    area: float = 0.0
    """Cross-section normal to the loading axis [m^2]."""


def build_geometry(params: SpecimenParameters) -> SpecimenGeometry:
    """Voxel centres in hash-grid cell order, the sphere cut out or made of the inclusion."""
    n, dx, half = params.voxels, params.dx, 0.5 * params.edge_length
    centres = -half + (np.arange(n) + 0.5) * dx
    lattice = np.stack(np.meshgrid(centres, centres, centres, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.einsum("ia,ia->i", lattice, lattice) < params.sphere_radius**2
    if params.generate == "cavity":
        lattice, inside, removed = lattice[~inside], np.zeros((~inside).sum(), bool), int(inside.sum())
    else:
        removed = 0
    order = cell_order(lattice, params.resolved_numerics.support_radius)
    positions, inside = lattice[order], inside[order]
    a = AXES.index(params.axis)
    depth = half - np.abs(positions[:, a])  # distance from the nearer loaded face
    held_depth = depth if params.boundary == "grips" else half - np.abs(positions).max(axis=1)  # any face
    thickness = params.grip_layers * dx
    inner_grip = (params.grip_layers - 0.5) * dx
    free_of_damage = held_depth - inner_grip <= (params.resolved_numerics.support_radius + dx) * (1.0 + 1e-6)
    layer = np.rint((positions[:, a] + half) / dx - 0.5).astype(np.int64)
    groups = {**grip_groups(layer, n, params.grip_layers),
              "shell": np.flatnonzero(held_depth < thickness),
              "grip_zone": np.flatnonzero(free_of_damage),
              "matrix": np.flatnonzero(~inside), "inclusion": np.flatnonzero(inside)}
    removed_or_included = removed if params.generate == "cavity" else int(inside.sum())
    radius = (3.0 * removed_or_included * dx**3 / (4.0 * math.pi)) ** (1.0 / 3.0)
    return SpecimenGeometry(positions, inside.astype(np.int32), groups, removed, radius)


def far_field_solution(params: SpecimenParameters, radius: float):
    """The closed-form field the exact boundary imposes: the sphere of volume-equivalent radius
    (docs/theory_specimens.md, 'Finite boxes and how to compare with SPH' (item 4)) in an infinite matrix under S along
    the axis (warpsph.core.elasticity); a
    plain box takes the uniform uniaxial field (an "inclusion" of the matrix itself, which perturbs
    nothing)."""
    from warpsph.core.elasticity import SphereInMatrix

    m = params.matrix
    inclusion = params.inclusion if params.generate == "inclusion" else m if params.generate == "box" else None
    radius = params.dx if params.generate == "box" else radius
    rigid = inclusion is not None and inclusion.rigid
    elastic = inclusion is not None and not rigid
    return SphereInMatrix(radius=radius, youngs_modulus=m.youngs_modulus,
                          poisson_ratio=m.poisson_ratio, remote_stress=params.resolved_remote_stress,
                          axis=AXES.index(params.axis),
                          inclusion_youngs_modulus=inclusion.youngs_modulus if elastic else None,
                          inclusion_poisson_ratio=inclusion.poisson_ratio if elastic else None, rigid=rigid)


def geometry_radius(problem: Problem) -> float:
    return problem.context.equivalent_radius


class FarFieldCheck(Recorder):
    """run.json's "verification" (--boundary exact): the final SPH stress against the closed form
    outside the sphere (R >= a + support, clear of the held shell by a support) and, for an
    inclusion, its mean strain against Eshelby's uniform one (R <= a - support); per unit S."""

    def __init__(self, params: SpecimenParameters, problem: Problem):
        self.params, self.problem = params, problem

    def finish(self, sim, outcome, record, out_dir) -> None:
        from warpsph.core.verification import (comparison_masks, interior_strain_errors, onset_prediction, pole_peak,
                                          stress_errors)

        if outcome.status != "completed":
            return
        params, geometry = self.params, self.problem.context
        solution = far_field_solution(params, geometry.equivalent_radius)
        reference = geometry.positions
        masks = comparison_masks(reference, geometry.equivalent_radius, params.resolved_numerics.support_radius,
                                 0.5 * params.edge_length, params.grip_layers * params.dx)
        stress = sim.fields.stress_pk1.numpy().astype(np.float64)
        axis = AXES.index(params.axis)
        equator = masks["outside"] & (np.abs(reference[:, axis]) < params.dx)
        out = {"equivalent_radius": geometry.equivalent_radius, "remote_stress": params.resolved_remote_stress,
               "outside": stress_errors(solution, reference, stress, masks["outside"], axis)
               if masks["outside"].any() else None,
               "equator": stress_errors(solution, reference, stress, equator, axis) if equator.any() else None}
        rigid = params.generate == "inclusion" and params.inclusion.rigid
        if params.generate == "inclusion" and not rigid and masks["inside"].any():
            strain = sim.fields.strain.numpy().astype(np.float64)
            out["inclusion"] = interior_strain_errors(solution, strain, masks["inside"])
        if params.generate == "inclusion":  # the pole's matrix side: a stiff sphere's hot spot
            axis_band = masks["outside"] & (np.linalg.norm(np.delete(reference, axis, axis=1), axis=1) < params.dx)
            out["pole"] = stress_errors(solution, reference, stress, axis_band, axis) if axis_band.any() else None
            out["pole_peak"] = pole_peak(solution, reference, self.problem.volumes, stress,
                                         self.problem.material_id == 0, geometry.equivalent_radius, params.dx,
                                         params.resolved_numerics.support_radius, axis)
        onset = record.get("first_damage")
        if onset and params.matrix.damageable:
            # the elastic field's equivalent strain there, averaged as the damage kernel averages it
            out["onset"] = onset_prediction(solution, reference, self.problem.volumes, onset["particles"][0],
                                            params.resolved_numerics.support_radius, params.matrix.youngs_modulus,
                                            params.matrix.initial_failure_strain, self.problem.material_id == 0)
            out["onset"]["measured_remote_stress"] = onset["remote_stress"]
        record["verification"] = out


class Specimen(ScenarioBase):
    name = "specimen"
    summary = ("Voxel specimen in uniaxial tension or compression, pulled by grips or held at a closed form: a "
               "box, a spherical pore or inclusion (elastic or rigid), generated grains and pores, or a "
               "segmented voxel image (.npy, .tif) with a phase table (docs/theory_specimens.md).")
    Parameters = SpecimenParameters
    outputs = ("response.csv",)

    def build(self, params: SpecimenParameters) -> Problem:
        if params.voxel_mode:
            return self._build_voxels(params)
        geometry = build_geometry(params)
        geometry.plan, geometry.area = params.plan(), params.edge_length**2
        materials = {"matrix": params.matrix}
        if params.generate == "inclusion":
            materials["inclusion"] = params.inclusion
        if params.boundary == "exact":
            solution = far_field_solution(params, geometry.equivalent_radius)
            conditions = [PrescribedDisplacement("shell", solution.displacement, "xyz", params.ramp_time)]
        else:
            conditions = self._grips(params, geometry.plan)
        body_id = None
        if params.generate == "inclusion" and params.inclusion.rigid:
            body_id = np.where(geometry.material_id == 1, 0, -1).astype(np.int32)  # the sphere: one body
        relaxation = self._relaxation(params, geometry.plan)
        return self._problem(params, geometry, materials, body_id, conditions, relaxation)

    def preflight(self, params: SpecimenParameters, device) -> None:
        """An image or grains box whose voxels (an upper bound on its particles) cannot fit the
        device: refused before the image is read."""
        if params.voxel_mode:
            from warpsph.core.model import check_fits

            voxels = params.microstructure.voxel_count(params.voxels)
            check_fits(voxels, params.microstructure.support_voxels, device, name="image")

    def _build_voxels(self, params: SpecimenParameters) -> Problem:
        """An image's or generated grains' specimen (warpsph.core.voxel_specimen), pulled by grips of matrix
        added at the loaded faces."""
        micro = params.microstructure
        phases = micro.phase_table()
        if micro.image is None:
            grains, labels = micro.generate(params.dx, params.voxels)
        else:
            labels = micro.labels(params.dx, params.voxels)
        axis = AXES.index(params.axis)
        geometry = voxel_geometry(labels, phases, micro.void_label, params.dx, axis, params.grip_layers,
                                  params.resolved_numerics.support_radius)
        if micro.image is None:
            geometry.grains = micro.grain_record(grains, labels, params.dx, params.voxels)
        extent = geometry.extent
        geometry.plan = params.plan(extent[axis], phases.materials[geometry.matrix])
        geometry.area = float(np.prod(np.delete(np.asarray(extent), axis)))
        return self._problem(params, geometry, geometry.materials, geometry.body_id,
                             self._grips(params, geometry.plan), self._relaxation(params, geometry.plan))

    def _relaxation(self, params: SpecimenParameters, plan: LoadPlan) -> RelaxationRule | None:
        """--relax's stopping rule, for every specimen kind: checked every 5% of a P-wave transit."""
        if not params.relax:
            return None
        return RelaxationRule(params.relax_tolerance, params.relax_force_tolerance, start_time=plan.ramp_time,
                              check_every=max(1, round(0.05 * plan.transit_time / self._dt(params))))

    @staticmethod
    def _grips(params: SpecimenParameters, plan: LoadPlan) -> list:
        """The two grips moving apart (tension) or together along the axis after the ramp, free across."""
        sign = 1.0 if params.loading == "tension" else -1.0
        low, high = [None] * 3, [None] * 3
        a = AXES.index(params.axis)
        low[a], high[a] = -sign * plan.grip_speed, sign * plan.grip_speed
        return [PrescribedVelocity("grip_low", tuple(low), plan.ramp_time),
                PrescribedVelocity("grip_high", tuple(high), plan.ramp_time),
                MirrorImage("grip_low_ghosts", "grip_low_plane", params.axis),
                MirrorImage("grip_high_ghosts", "grip_high_plane", params.axis)]

    @staticmethod
    def _problem(params, geometry, materials, body_id, conditions, relaxation) -> Problem:
        n = geometry.positions.shape[0]
        return Problem(positions=geometry.positions, volumes=np.full(n, params.dx**3), body_id=body_id,
                       track_dissipation=True, material_id=geometry.material_id, materials=materials,
                       spacing=params.dx, numerics=params.resolved_numerics, end_time=geometry.plan.end_time,
                       frames=params.frames, groups=geometry.groups, conditions=conditions + [NoDamage("grip_zone")],
                       damping=geometry.plan.damping, relaxation=relaxation, context=geometry)

    @staticmethod
    def _load_scale(params: SpecimenParameters):
        """t -> the remote stress the exact boundary imposes then [Pa] (its ramp); None for grips."""
        if params.boundary != "exact":
            return None
        stress, ramp = params.resolved_remote_stress, params.ramp_time

        def load(t: float) -> float:
            return stress * (0.5 * (1.0 - math.cos(math.pi * t / ramp)) if 0.0 < t < ramp else 1.0 if t > 0 else 0.0)

        return load

    @staticmethod
    def _dt(params: SpecimenParameters) -> float:
        fastest = max(m.p_wave_speed for m in (params.matrix, params.inclusion) if m is not None and not m.rigid)
        return params.resolved_numerics.courant * params.dx / fastest

    def recorders(self, params, problem, model, sim) -> list:
        axis = AXES.index(params.axis)
        low, high = problem.groups["grip_low"], problem.groups["grip_high"]
        # rigid grips stretch the length between their innermost layers; held faces follow the
        # field, so their centroids' distance is the gauge
        plan = problem.context.plan
        gauge = plan.gauge_length if params.boundary == "grips" else \
            float(problem.positions[high, axis].mean() - problem.positions[low, axis].mean())
        planes = (problem.groups["grip_low_plane"], problem.groups["grip_high_plane"]) \
            if params.boundary == "grips" else None
        recorders = [UniaxialResponse(model, sim, low, high, axis, gauge, problem.context.area,
                                      compression=params.loading == "compression", planes=planes),
                     DamageOnset(model, problem.positions, geometry_radius(problem), params.resolved_numerics.support_radius,
                                 axis, load_scale=self._load_scale(params))]
        if problem.relaxation is not None:
            recorders.append(RelaxationMonitor(problem.relaxation, model))
        if params.boundary == "exact":
            recorders.append(FarFieldCheck(params, problem))
        return recorders

    def describe(self, params: SpecimenParameters, problem: Problem) -> dict:
        geometry = problem.context
        if params.voxel_mode:
            return self._describe_voxels(params, geometry)
        pore_volume = geometry.removed * params.dx**3
        return {
            "edge_voxels": params.voxels, "edge": params.edge_length, "sphere_radius": params.sphere_radius,
            "sphere_radius_voxels": params.sphere_radius / params.dx,
            "pore_voxels": geometry.removed,
            "pore_equivalent_radius": (3.0 * pore_volume / (4.0 * math.pi)) ** (1.0 / 3.0),
            "inclusion_particles": int(geometry.groups["inclusion"].size),
            "grip_layers": params.grip_layers, "gauge_length": params.gauge_length, "grip_speed": params.grip_speed,
            "strain_rate": params.resolved_strain_rate, "ramp_time": params.ramp_time,
            "transit_time": params.transit_time,
            "damage_free_particles": int(geometry.groups["grip_zone"].size),
            "equivalent_radius": geometry.equivalent_radius, "damping": params.damping,
            "remote_stress": params.resolved_remote_stress if params.boundary == "exact" else None,
            "held_particles": int(geometry.groups["shell" if params.boundary == "exact" else "grip_low"].size
                                  + (0 if params.boundary == "exact" else geometry.groups["grip_high"].size)),
        }

    @staticmethod
    def _describe_voxels(params: SpecimenParameters, geometry) -> dict:
        plan = geometry.plan
        ids, counts = np.unique(geometry.material_id, return_counts=True)
        names = list(geometry.materials)
        solid = geometry.groups["solid"]
        fractions = np.bincount(geometry.material_id[solid], minlength=len(names)) / np.prod(geometry.image_shape)
        return {
            "image_shape": list(geometry.image_shape), "extent": list(geometry.extent), "spacing": params.dx,
            "matrix": geometry.matrix, "bodies": geometry.bodies, "pore_voxels": geometry.pores,
            "labels": {str(label): name for label, name in (geometry.labels or {}).items()},
            "porosity": geometry.pores / float(np.prod(geometry.image_shape)),
            "particles_by_material": {names[k]: int(c) for k, c in zip(ids, counts)},
            "volume_fractions": {name: float(f) for name, f in zip(names, fractions)},
            "grip_layers": params.grip_layers, "gauge_length": plan.gauge_length, "grip_speed": plan.grip_speed,
            "strain_rate": plan.resolved_strain_rate, "ramp_time": plan.ramp_time, "transit_time": plan.transit_time,
            "cross_section": geometry.area, "damage_free_particles": int(geometry.groups["grip_zone"].size),
            "held_particles": int(geometry.groups["grip_low"].size + geometry.groups["grip_high"].size),
            **({"grains": geometry.grains} if geometry.grains is not None else {}),
        }

    def notes(self, params: SpecimenParameters) -> list[str]:
        r = 0.0 if params.voxel_mode else params.sphere_radius
        if params.boundary == "grips" and r > 0 and 0.5 * params.edge_length < 5.0 * r:
            return [f"the box half-width is {0.5 * params.edge_length / r:.2g} R: the sphere's stress field still "
                    f"reaches the faces (docs/theory_specimens.md, 'Finite boxes and how to compare with SPH': about "
                    f"2.5% along the axis at 5 R)"]
        return []

    def done(self, record: dict) -> str:
        response = record.get("response")
        if not response:
            return ""
        return (f"peak axial stress {response['peak_stress'] / 1e6:.4g} MPa at strain "
                f"{response['strain_at_peak']:.3g}, "
                f"damaged volume fraction {response['final_damaged_volume_fraction']:.3g}")


SPECIMEN = Specimen()
SCENARIO = SPECIMEN
