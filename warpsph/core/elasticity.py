"""Closed-form 3D linear elasticity of a sphere in an infinite matrix under a remote uniaxial stress.

Host code (NumPy, float64, no Warp): the exact fields that verification tests, plots and boundary
layers compare SPH with. A sphere of radius a sits at the origin of an infinite isotropic matrix
(E, nu) loaded by a remote uniaxial stress S along ``axis`` (0, 1, 2 for x, y, z). Three cases:

* a spherical cavity (Southwell & Gough 1926, Goodier 1933; docs/theory_specimens.md, 'Closed forms: the spherical pore'),
* a bonded rigid sphere (docs/theory_specimens.md, 'Closed forms: the bonded rigid sphere'),
* a bonded elastic sphere (E_i, nu_i) (Eshelby 1957; docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere').

The matrix field of all three is one Papkovich-Neuber ansatz (docs/theory_specimens.md, 'Closed forms: one ansatz for
the pore and the bonded spheres'): the uniform field
plus the potentials phi = A/R + B d^2(1/R)/dz^2, psi = C d(1/R)/dz e_z, with A, B, C from the two
contrasts Gamma (shear) and Lambda (bulk). Inside the elastic sphere the strain is Eshelby's
uniform strain (docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere'). docs/theory_specimens.md writes the
solution for a load along z; another axis is
the same solution in cyclically permuted coordinates (local z = the loading axis).

Conventions, everywhere in this module:

* points [m] relative to the sphere's centre (shift them if the sphere is elsewhere);
  displacements [m], strains [-], stresses [Pa];
* a point with R = |x| < a (1 - SURFACE_TOLERANCE) is inside the sphere, any other is matrix: the
  matrix owns the surface, so a field evaluated on R = a is the matrix-side value even where
  rounding put the point a few ulps inside (a n / |n| often does);
* inside a cavity the fields are the exterior formulas continued analytically (smooth down to
  R -> 0, where they diverge): no material is there, but particles of a voxelised cavity whose
  volume-equivalent radius is a (docs/theory_specimens.md, 'Finite boxes and how to compare with SPH' (item 4)) may sit
  slightly inside R = a, and they
  get the nearest meaningful value rather than NaN. :meth:`SphereInMatrix.interior_strain` and
  :meth:`~SphereInMatrix.interior_stress` of a cavity are NaN;
* inside the rigid sphere the displacement and the strain are 0 and the stress is the uniform
  limit of Eshelby's interior stress as mu_i, K_i -> infinity (the stress the bonded sphere carries,
  whose traction equals the matrix's on R = a);
* strains and stresses are analytic derivatives of the displacement (no finite differences).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from warpsph.io.params import ParameterError

CAVITY, RIGID, ELASTIC = "cavity", "rigid", "elastic"
EQUATOR, POLE = "equator", "pole"
SURFACE_TOLERANCE = 1.0e-12
"""Points with R >= a (1 - SURFACE_TOLERANCE) are matrix points: rounding of a point put on R = a
is a few 1e-16 relative, far below this, and no physical point of interest lies this close."""


def youngs_and_poisson(bulk_modulus: float, shear_modulus: float) -> tuple[float, float]:
    """Young's modulus E [Pa] and Poisson's ratio nu [-] of an isotropic solid of bulk modulus K [Pa]
    and shear modulus G [Pa]: E = 9KG/(3K+G), nu = (3K-2G)/(2(3K+G)). docs/theory_specimens.md, 'Phase data of the clay
    rock' lists the mineral
    phases by K and G (quartz K = 37 GPa, G = 44 GPa -> E = 94.5 GPa, nu = 0.074)."""
    return 9.0 * bulk_modulus * shear_modulus / (3.0 * bulk_modulus + shear_modulus), \
        (3.0 * bulk_modulus - 2.0 * shear_modulus) / (2.0 * (3.0 * bulk_modulus + shear_modulus))


class Constants(NamedTuple):
    """The constants of the ansatz of docs/theory_specimens.md, 'Closed forms: one ansatz for the pore and the bonded
    spheres', all dimensionless: the shear contrast
    Gamma = (mu_i - mu)/((7-5nu)mu + (8-10nu)mu_i), the bulk contrast Lambda = (K - K_i)/(3K_i + 4mu),
    and A, B, C of the potentials in units of S a^3, S a^5 and S a^3."""

    gamma: float
    lam: float
    a: float
    b: float
    c: float


class Concentration(NamedTuple):
    """Local over remote ratios at one matrix-side point of the surface R = a (docs/theory_specimens.md, 'Closed forms:
    the spherical pore', 1.3,
    1.4, 1.8), all per unit S (a compressive S gives the same numbers as a tensile one).

    location: "equator" (R = a in the plane normal to the axis) or "pole" (R = a on the axis).
    stress: sigma_axis,axis / S (K_t for the cavity's equator).
    energy: c_w = w / w_inf, w = sigma:eps/2, w_inf = S^2/(2E) (docs/theory_specimens.md, 'Where damage starts: onset
    loads from the stress concentration').
    energy_strain: k_w = sqrt(c_w), the ratio of the energy-equivalent strain sqrt(2w/E).
    principal_strain: k_eps = largest principal strain / (S/E).
    """

    location: str
    stress: float
    energy: float
    energy_strain: float
    principal_strain: float


@dataclass(frozen=True)
class SphereInMatrix:
    """A sphere of radius a at the origin of an infinite isotropic matrix under a remote uniaxial
    stress S along ``axis`` (docs/theory_specimens.md): a cavity when no inclusion modulus is given and
    ``rigid`` is False, a bonded rigid sphere when ``rigid``, else a bonded elastic sphere.
    Validated on construction (:class:`~warpsph.io.params.ParameterError`)."""

    radius: float
    """sphere (or cavity) radius a [m], > 0"""
    youngs_modulus: float
    """matrix Young's modulus E [Pa], > 0"""
    poisson_ratio: float
    """matrix Poisson's ratio nu [-], in (-1, 0.5)"""
    remote_stress: float
    """remote uniaxial stress S [Pa], tension > 0; any finite value"""
    axis: int = 0
    """loading axis: 0, 1 or 2 for x, y, z"""
    inclusion_youngs_modulus: float | None = None
    """elastic inclusion's Young's modulus E_i [Pa], > 0; None for a cavity or a rigid sphere"""
    inclusion_poisson_ratio: float | None = None
    """elastic inclusion's Poisson's ratio nu_i [-], in (-1, 0.5); given with E_i"""
    rigid: bool = False
    """a bonded rigid sphere (then no inclusion modulus)"""

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Rejects a value outside its range, naming the field, the value and what is allowed."""
        for name in ("radius", "youngs_modulus"):
            _finite_positive(name, getattr(self, name))
        _poisson("poisson_ratio", self.poisson_ratio)
        if not _is_real(self.remote_stress) or not math.isfinite(self.remote_stress):
            raise ParameterError("remote_stress", self.remote_stress, "a finite number")
        if not isinstance(self.axis, numbers.Integral) or isinstance(self.axis, bool) or self.axis not in (0, 1, 2):
            raise ParameterError("axis", self.axis, "0, 1 or 2 (x, y, z)")
        if not isinstance(self.rigid, bool):
            raise ParameterError("rigid", self.rigid, "True or False")
        given = (self.inclusion_youngs_modulus is not None, self.inclusion_poisson_ratio is not None)
        if given[0] != given[1]:
            raise ParameterError("inclusion_poisson_ratio", self.inclusion_poisson_ratio,
                                 "given together with inclusion_youngs_modulus (both or neither)")
        if given[0] and self.rigid:
            raise ParameterError("rigid", self.rigid, "False when an inclusion modulus is given")
        if given[0]:
            _finite_positive("inclusion_youngs_modulus", self.inclusion_youngs_modulus)
            _poisson("inclusion_poisson_ratio", self.inclusion_poisson_ratio)

    # -- moduli and constants ------------------------------------------------------------------

    @property
    def kind(self) -> str:
        """"cavity" (docs/theory_specimens.md, 'Closed forms: the spherical pore'), "rigid" (1.3) or "elastic" (1.4)."""
        if self.rigid:
            return RIGID
        return CAVITY if self.inclusion_youngs_modulus is None else ELASTIC

    @property
    def shear_modulus(self) -> float:
        """matrix shear modulus mu = E/(2(1+nu)) [Pa] (docs/theory_specimens.md, 'Notation for the sphere problems',
        notation)"""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def bulk_modulus(self) -> float:
        """matrix bulk modulus K = E/(3(1-2nu)) [Pa] (docs/theory_specimens.md, 'Notation for the sphere problems',
        notation)"""
        return self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson_ratio))

    @property
    def inclusion_shear_modulus(self) -> float:
        """inclusion shear modulus mu_i [Pa]: 0 for a cavity, inf for the rigid sphere (docs/theory_specimens.md,
        'Closed forms: one ansatz for the pore and the bonded spheres')"""
        if self.kind != ELASTIC:
            return 0.0 if self.kind == CAVITY else math.inf
        return self.inclusion_youngs_modulus / (2.0 * (1.0 + self.inclusion_poisson_ratio))

    @property
    def inclusion_bulk_modulus(self) -> float:
        """inclusion bulk modulus K_i [Pa]: 0 for a cavity, inf for the rigid sphere (docs/theory_specimens.md, 'Closed
        forms: one ansatz for the pore and the bonded spheres')"""
        if self.kind != ELASTIC:
            return 0.0 if self.kind == CAVITY else math.inf
        return self.inclusion_youngs_modulus / (3.0 * (1.0 - 2.0 * self.inclusion_poisson_ratio))

    def constants(self) -> Constants:
        """Gamma, Lambda, A, B, C of docs/theory_specimens.md, 'Closed forms: one ansatz for the pore and the bonded
        spheres' (table there: cavity and rigid rows are the
        limits mu_i = K_i = 0 and mu_i, K_i -> infinity of the elastic formulas):

            A = (1-2nu)/(1+nu) Lambda + 5(5-4nu)/6 Gamma,   B = Gamma/2,   C = 5 Gamma/2
        """
        nu, mu, k = self.poisson_ratio, self.shear_modulus, self.bulk_modulus
        if self.kind == RIGID:
            gamma, lam = 1.0 / (2.0 * (4.0 - 5.0 * nu)), -1.0 / 3.0
        else:
            mu_i, k_i = self.inclusion_shear_modulus, self.inclusion_bulk_modulus
            gamma = (mu_i - mu) / ((7.0 - 5.0 * nu) * mu + (8.0 - 10.0 * nu) * mu_i)
            lam = (k - k_i) / (3.0 * k_i + 4.0 * mu)
        a = (1.0 - 2.0 * nu) / (1.0 + nu) * lam + 5.0 * (5.0 - 4.0 * nu) / 6.0 * gamma
        return Constants(gamma, lam, a, gamma / 2.0, 5.0 * gamma / 2.0)

    # -- interior (docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere')
    # ---------------------------------------------------------------

    def interior_strain(self) -> np.ndarray:
        """The uniform strain inside the sphere (3, 3) [-], Eshelby (docs/theory_specimens.md, 'Closed forms: Eshelby's
        elastic sphere'):

            theta_in = theta_inf (3K + 4mu)/(3K_i + 4mu),   e_in = e_inf / (1 + beta (mu_i/mu - 1)),
            beta = 2(4-5nu)/(15(1-nu)),   theta_inf = S/(3K),   e_inf = S/(2mu) dev(e_a x e_a)

        0 for the rigid sphere; NaN for a cavity (no material)."""
        if self.kind == CAVITY:
            return np.full((3, 3), np.nan)
        if self.kind == RIGID:
            return np.zeros((3, 3))
        volumetric, deviatoric = self._eshelby_factors()
        theta = self.remote_stress / (3.0 * self.bulk_modulus) * volumetric
        e = self.remote_stress / (2.0 * self.shear_modulus) * deviatoric
        return self._axial_tensor(theta / 3.0 + 2.0 * e / 3.0, theta / 3.0 - e / 3.0)

    def interior_stress(self) -> np.ndarray:
        """The uniform stress inside the sphere (3, 3) [Pa]: sigma_in = K_i theta_in I + 2 mu_i e_in
        (docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere'); for the rigid sphere its limit mu_i, K_i
        -> infinity,
        S [(3K + 4mu)/(9K) I + dev(e_a x e_a)/beta] (finite); NaN for a cavity."""
        if self.kind == CAVITY:
            return np.full((3, 3), np.nan)
        s, nu = self.remote_stress, self.poisson_ratio
        if self.kind == RIGID:
            mean = s * (3.0 * self.bulk_modulus + 4.0 * self.shear_modulus) / (9.0 * self.bulk_modulus)
            dev = s / (2.0 * (4.0 - 5.0 * nu) / (15.0 * (1.0 - nu)))
        else:
            volumetric, deviatoric = self._eshelby_factors()
            mean = self.inclusion_bulk_modulus * s / (3.0 * self.bulk_modulus) * volumetric
            dev = self.inclusion_shear_modulus / self.shear_modulus * s * deviatoric
        return self._axial_tensor(mean + 2.0 * dev / 3.0, mean - dev / 3.0)

    def _eshelby_factors(self) -> tuple[float, float]:
        """theta_in/theta_inf and e_in/e_inf of the elastic sphere (docs/theory_specimens.md, 'Closed forms: Eshelby's
        elastic sphere')."""
        nu, mu, k = self.poisson_ratio, self.shear_modulus, self.bulk_modulus
        beta = 2.0 * (4.0 - 5.0 * nu) / (15.0 * (1.0 - nu))
        return ((3.0 * k + 4.0 * mu) / (3.0 * self.inclusion_bulk_modulus + 4.0 * mu),
                1.0 / (1.0 + beta * (self.inclusion_shear_modulus / mu - 1.0)))

    def _axial_tensor(self, axial: float, lateral: float) -> np.ndarray:
        """diag(lateral) with `axial` on the loading axis."""
        t = np.diag(np.full(3, lateral, dtype=np.float64))
        t[self.axis, self.axis] = axial
        return t

    # -- fields ---------------------------------------------------------------------------------

    def displacement(self, points) -> np.ndarray:
        """Displacement [m] at points [m] of shape (..., 3): the exterior formula of docs/theory_specimens.md, 'Closed
        forms: one ansatz for the pore and the bonded spheres'
        for R >= a,

            2mu u_x = x [A/R^3 - 3B/R^5 + 15B z^2/R^7 - 3C z^2/R^5] - 2mu nu S x/E   (u_y alike)
            2mu u_z = z [A/R^3 - 9B/R^5 + 15B z^2/R^7 + (4nu-2)C/R^3 - 3C z^2/R^5] + 2mu S z/E

        (z the loading axis); for R < a: eps_in x (elastic, docs/theory_specimens.md, 'Closed forms: Eshelby's elastic
        sphere', continuous with the
        exterior on R = a), 0 (rigid), the exterior formula continued (cavity)."""
        return self._field(points, "displacement")

    def strain(self, points) -> np.ndarray:
        """Small strain (..., 3, 3) [-] at points [m] (..., 3): the analytic symmetric gradient of
        :meth:`displacement` (docs/theory_specimens.md, 'Closed forms: one ansatz for the pore and the bonded spheres')
        for R >= a, :meth:`interior_strain` for R < a (the
        exterior formula continued inside a cavity)."""
        return self._field(points, "strain")

    def stress(self, points) -> np.ndarray:
        """Cauchy stress (..., 3, 3) [Pa] at points [m] (..., 3): Hooke's law of the matrix on
        :meth:`strain` for R >= a (docs/theory_specimens.md, 'Closed forms: one ansatz for the pore and the bonded
        spheres'), :meth:`interior_stress` for R < a (the
        exterior formula continued inside a cavity)."""
        return self._field(points, "stress")

    def _field(self, points, what: str) -> np.ndarray:
        x = np.asarray(points, dtype=np.float64)
        if x.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3) (got {x.shape})")
        flat = x.reshape(-1, 3)
        tail = (3,) if what == "displacement" else (3, 3)
        out = np.empty((len(flat),) + tail)
        outside = np.einsum("ij,ij->i", flat, flat) >= (self.radius * (1.0 - SURFACE_TOLERANCE))**2
        if self.kind == CAVITY:
            outside[:] = True  # the exterior formula continued into the hole (module docstring)
        if outside.any():
            out[outside] = self._exterior(flat[outside], what)
        inside = ~outside
        if inside.any():
            if what == "displacement":
                out[inside] = flat[inside] @ self.interior_strain().T
            else:
                out[inside] = self.interior_strain() if what == "strain" else self.interior_stress()
        return out.reshape(x.shape[:-1] + tail)

    def _exterior(self, x: np.ndarray, what: str) -> np.ndarray:
        """The matrix field at points (n, 3) with R >= a, from the z-solution in local coordinates
        (local axes: (axis+1, axis+2, axis) mod 3, a cyclic permutation: a proper rotation)."""
        order = [(self.axis + 1) % 3, (self.axis + 2) % 3, self.axis]
        back = np.argsort(order)
        s = x[:, order] / self.radius
        nu, mu, load = self.poisson_ratio, self.shear_modulus, self.remote_stress
        uniform = np.array([-nu, -nu, 1.0]) / self.youngs_modulus
        w, grad = _perturbation(s, nu, self.constants())
        if what == "displacement":
            return (load * self.radius * (w / (2.0 * mu) + s * uniform))[:, back]
        eps = load * ((grad + grad.transpose(0, 2, 1)) / (4.0 * mu) + np.diag(uniform))
        if what == "stress":
            lame = 2.0 * mu * nu / (1.0 - 2.0 * nu)
            eps = 2.0 * mu * eps + lame * np.trace(eps, axis1=1, axis2=2)[:, None, None] * np.eye(3)
        return eps[:, back][:, :, back]

    # -- profiles and concentrations ------------------------------------------------------------

    def equator_profile(self, rho) -> dict[str, np.ndarray]:
        """Stress per unit S along a ray in the equatorial plane at rho = R/a (docs/theory_specimens.md, 'Closed forms:
        one ansatz for the pore and the bonded spheres'):

            axial  = 1 + (A - 2(1-nu)C)/rho^3 - 9B/rho^5     (sigma along the loading axis)
            radial = -2(A + nu C)/rho^3 + 12B/rho^5
            hoop   = (A - 2nu C)/rho^3 - 3B/rho^5

        For rho < 1 the values :meth:`stress` gives there (uniform inside an inclusion; inside a
        cavity the same formula continued)."""
        rho, nu, (_, _, a, b, c) = np.asarray(rho, dtype=np.float64), self.poisson_ratio, self.constants()
        out = {"axial": 1.0 + (a - 2.0 * (1.0 - nu) * c) / rho**3 - 9.0 * b / rho**5,
               "radial": -2.0 * (a + nu * c) / rho**3 + 12.0 * b / rho**5,
               "hoop": (a - 2.0 * nu * c) / rho**3 - 3.0 * b / rho**5}
        inner = self._unit_interior_stress()
        lateral = inner[(self.axis + 1) % 3, (self.axis + 1) % 3]
        return self._interior_profile(rho, out, {"axial": inner[self.axis, self.axis], "radial": lateral,
                                                 "hoop": lateral})

    def axis_profile(self, rho) -> dict[str, np.ndarray]:
        """Stress per unit S along the loading axis at rho = R/a (docs/theory_specimens.md, 'Closed forms: one ansatz
        for the pore and the bonded spheres'):

            axial   = 1 - (2A - (10-4nu)C)/rho^3 - 24B/rho^5
            lateral = (A - (3-4nu)C)/rho^3 + 12B/rho^5        (both normal components across the axis)

        For rho < 1 the values :meth:`stress` gives there (uniform inside an inclusion; inside a
        cavity the same formula continued)."""
        rho, nu, (_, _, a, b, c) = np.asarray(rho, dtype=np.float64), self.poisson_ratio, self.constants()
        out = {"axial": 1.0 - (2.0 * a - (10.0 - 4.0 * nu) * c) / rho**3 - 24.0 * b / rho**5,
               "lateral": (a - (3.0 - 4.0 * nu) * c) / rho**3 + 12.0 * b / rho**5}
        inner = self._unit_interior_stress()
        return self._interior_profile(rho, out, {"axial": inner[self.axis, self.axis],
                                                 "lateral": inner[(self.axis + 1) % 3, (self.axis + 1) % 3]})

    def _unit_interior_stress(self) -> np.ndarray:
        return replace(self, remote_stress=1.0).interior_stress()

    def _interior_profile(self, rho, outside: dict, inside: dict) -> dict[str, np.ndarray]:
        if self.kind == CAVITY:
            return outside
        return {k: np.where(rho >= 1.0 - SURFACE_TOLERANCE, v, inside[k]) for k, v in outside.items()}

    def stress_concentration(self, location: str | None = None) -> Concentration:
        """Local/remote ratios at the matrix side of the surface (docs/theory_specimens.md):
        at ``location`` ("equator" or "pole"), by default the one of the two with the larger
        sigma_axis,axis / S (the cavity's equator, K_t = (27-15nu)/(2(7-5nu)); the rigid or stiff
        sphere's pole, 9(1-nu)/((1+nu)(4-5nu)) for the rigid one)."""
        if location is None:
            spots = [self.stress_concentration(where) for where in (EQUATOR, POLE)]
            return max(spots, key=lambda c: c.stress)
        if location not in (EQUATOR, POLE):
            raise ValueError(f"location must be 'equator' or 'pole' (got {location!r})")
        unit = replace(self, remote_stress=1.0)
        point = np.zeros((1, 3))
        point[0, self.axis if location == POLE else (self.axis + 1) % 3] = self.radius
        sigma, eps = unit._exterior(point, "stress")[0], unit._exterior(point, "strain")[0]
        energy = float(np.sum(sigma * eps)) * self.youngs_modulus
        return Concentration(location, float(sigma[self.axis, self.axis]), energy, math.sqrt(energy),
                             float(np.linalg.eigvalsh(eps)[-1]) * self.youngs_modulus)


def _perturbation(s: np.ndarray, nu: float, k: Constants) -> tuple[np.ndarray, np.ndarray]:
    """The perturbation w = 2mu u'/(S a) of the z-solution at dimensionless points s = x/a (n, 3)
    and its gradient dw_i/ds_j (n, 3, 3) (docs/theory_specimens.md, 'Closed forms: one ansatz for the pore and the
    bonded spheres'): w = s P + e_z z Q with

        P = A/R^3 - 3B/R^5 + 15B z^2/R^7 - 3C z^2/R^5,   Q = -6B/R^5 + (4nu-2) C/R^3,
        dP/ds_j = s_j (-3A/R^5 + 15B/R^7 - 105B z^2/R^9 + 15C z^2/R^7) + delta_jz z (30B/R^7 - 6C/R^5),
        dQ/ds_j = s_j (30B/R^7 - 3(4nu-2) C/R^5)."""
    r2 = np.einsum("ij,ij->i", s, s)
    z = s[:, 2]
    inv = 1.0 / r2
    r3 = inv * np.sqrt(inv)
    r5, r7, r9 = r3 * inv, r3 * inv**2, r3 * inv**3
    p = k.a * r3 - 3.0 * k.b * r5 + 15.0 * k.b * z**2 * r7 - 3.0 * k.c * z**2 * r5
    q = -6.0 * k.b * r5 + (4.0 * nu - 2.0) * k.c * r3
    p_r = -3.0 * k.a * r5 + 15.0 * k.b * r7 - 105.0 * k.b * z**2 * r9 + 15.0 * k.c * z**2 * r7
    p_z = 30.0 * k.b * r7 - 6.0 * k.c * r5
    q_r = 30.0 * k.b * r7 - 3.0 * (4.0 * nu - 2.0) * k.c * r5
    w = s * p[:, None]
    w[:, 2] += z * q
    grad = p[:, None, None] * np.eye(3) + s[:, :, None] * (s * p_r[:, None])[:, None, :]
    grad[:, :, 2] += s * (z * p_z)[:, None]
    grad[:, 2, 2] += q
    grad[:, 2, :] += (z * q_r)[:, None] * s
    return w, grad


def _is_real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _finite_positive(name: str, value) -> None:
    if not _is_real(value) or not math.isfinite(value) or value <= 0.0:
        raise ParameterError(name, value, "a finite number > 0")


def _poisson(name: str, value) -> None:
    if not _is_real(value) or not -1.0 < value < 0.5:
        raise ParameterError(name, value, "a number in (-1, 0.5)")
