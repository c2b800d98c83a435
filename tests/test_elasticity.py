"""warpsph.core.elasticity against what docs/theory_specimens.md give (pure NumPy, float64).

Each solution is checked by two kinds of property that a wrong sign or constant cannot satisfy
together: its boundary or interface condition (traction-free cavity, fixed rigid surface,
continuous displacement and traction of the elastic sphere) and the closed-form numbers printed
in docs/theory_specimens.md; equilibrium, the far field and the rotated axes check the field formulas themselves.
test_a_wrong_constant_is_caught shows the boundary checks fail when A, B or C is off.
"""

import numpy as np
import pytest

from warpsph.core.elasticity import Constants, SphereInMatrix, youngs_and_poisson
from warpsph.io.params import ParameterError

RADIUS, YOUNG, LOAD = 2.0e-5, 5.0e9, 3.0e6  # a 20 um grain in a 5 GPa clay under 3 MPa
EPS = 1e-13  # per unit S: the fields are sums of O(1) terms, so a few hundred ulps
QUARTZ = youngs_and_poisson(37.0e9, 44.0e9)  # docs/theory_specimens.md, 'Phase data of the clay rock'
CALCITE = youngs_and_poisson(76.8e9, 32.0e9)


def cavity(nu=0.3, axis=2, **kw):
    return SphereInMatrix(RADIUS, YOUNG, nu, LOAD, axis=axis, **kw)


def rigid(nu=0.3, axis=2):
    return cavity(nu, axis, rigid=True)


def elastic(nu=0.3, axis=2, young_i=QUARTZ[0], nu_i=QUARTZ[1], young=YOUNG):
    return SphereInMatrix(RADIUS, young, nu, LOAD, axis=axis, inclusion_youngs_modulus=young_i,
                          inclusion_poisson_ratio=nu_i)


def directions(n, seed=1):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1)[:, None]


def exterior_points(n, seed=2, rho=(1.05, 4.0)):
    return directions(n, seed) * RADIUS * np.random.default_rng(seed + 1).uniform(*rho, size=(n, 1))


def at(model, *, equator=False, pole=False):
    """The matrix-side surface point on the equator (first lateral axis) or the pole."""
    x = np.zeros((1, 3))
    x[0, model.axis if pole else (model.axis + 1) % 3] = model.radius
    return x


def assert_printed(value, printed: str, units: float = 0.5):
    """value equals docs/theory_specimens.md's printed number to the digits printed: within half a unit of the
    last digit; units=1 for the three entries docs/theory_specimens.md rounded twice (0.67045 -> 0.6705 -> 0.671,
    1.93846 -> 1.9385 -> 1.939, 2.6748 -> 2.675 -> 2.68), whose exact values are asserted beside."""
    decimals = len(printed.partition(".")[2])
    assert abs(value - float(printed)) <= units * 10.0**-decimals + 1e-12, (value, printed)


def boundary_residual(model, n=400):
    """The case's own condition on R = a, per unit S: cavity |sigma.n|, rigid 2mu|u|/(S a),
    elastic max(2mu|u_out - eps_in x|/(S a), |sigma_out.n - sigma_in.n|/S)."""
    normal = directions(n, seed=7)
    x = RADIUS * normal
    s, scale = model.remote_stress, 2.0 * model.shear_modulus / (model.remote_stress * RADIUS)
    traction = np.einsum("nij,nj->ni", model.stress(x), normal)
    if model.kind == "cavity":
        return np.abs(traction).max() / s
    if model.kind == "rigid":
        return np.abs(model.displacement(x)).max() * scale
    jump_u = np.abs(model.displacement(x) - x @ model.interior_strain().T).max() * scale
    return max(jump_u, np.abs(traction - normal @ model.interior_stress().T).max() / s)


# -- 1.1 spherical cavity -------------------------------------------------------------------------

@pytest.mark.parametrize("nu, kt, hoop, pole", [(0.0, "1.9286", "-0.2143", "-0.2143"), (0.2, "2.0000", "0", "-0.5"),
                                                 (0.25, "2.0217", "0.0652", "-0.5870"),
                                                 (0.3, "2.0455", "0.1364", "-0.6818")])
def test_cavity_equator_and_pole_match_the_table(nu, kt, hoop, pole):
    m = cavity(nu)
    ring = RADIUS * np.array([[np.cos(t), np.sin(t), 0.0] for t in np.linspace(0, 2 * np.pi, 9)[:-1]])
    sigma = m.stress(ring) / LOAD
    np.testing.assert_allclose(sigma[:, 2, 2], (27 - 15 * nu) / (2 * (7 - 5 * nu)), rtol=EPS)  # K_t
    assert_printed(sigma[0, 2, 2], kt)
    assert_printed(sigma[0, 1, 1], hoop)  # hoop at (a, 0, 0) is sigma_yy
    np.testing.assert_allclose(sigma[0, 1, 1], 3 * (5 * nu - 1) / (2 * (7 - 5 * nu)), atol=EPS)
    np.testing.assert_allclose(sigma[0, 0, 0], 0.0, atol=EPS)  # radial = normal traction: free surface
    top = m.stress(at(m, pole=True))[0] / LOAD
    np.testing.assert_allclose([top[0, 0], top[1, 1]], -3 * (1 + 5 * nu) / (2 * (7 - 5 * nu)), atol=EPS)
    assert_printed(top[0, 0], pole)
    np.testing.assert_allclose(top[2, 2], 0.0, atol=EPS)  # normal traction at the pole
    if nu == 0.2:
        assert sigma[0, 2, 2] == pytest.approx(2.0, abs=1e-15)  # exact in binary up to one rounding


def test_cavity_at_nu_half_tends_to_the_last_table_column():
    m = cavity(0.5 - 1e-9)
    assert_printed(m.stress_concentration().stress, "2.1667")  # 13/6
    assert_printed(m.axis_profile(1.0)["lateral"], "-1.1667")


def test_cavity_surface_is_traction_free():
    for axis in (0, 1, 2):
        for nu in (0.0, 0.25, 0.3, 0.45):
            assert boundary_residual(cavity(nu, axis)) < EPS  # seen 2e-14 (at nu = 0.45)


def test_cavity_matches_southwell_gough_in_cylindrical_components():
    nu, x = 0.27, exterior_points(300)
    m = cavity(nu)
    sigma = m.stress(x) / LOAD
    r, big_r = np.hypot(x[:, 0], x[:, 1]), np.linalg.norm(x, axis=1)
    e_r = np.stack([x[:, 0] / r, x[:, 1] / r, 0 * r], 1)
    e_t = np.stack([-x[:, 1] / r, x[:, 0] / r, 0 * r], 1)
    comp = {k: np.einsum("ni,nij,nj->n", p, sigma, q) for k, (p, q) in
            {"rr": (e_r, e_r), "tt": (e_t, e_t), "zr": (np.tile([0, 0, 1.0], (len(x), 1)), e_r)}.items()}
    q, a3, c2, c4 = 1 / (14 - 10 * nu), (RADIUS / big_r) ** 3, (RADIUS / big_r) ** 2, (r / big_r) ** 2
    expect = {"rr": q * a3 * (9 - 15 * nu - 12 * c2 - c4 * (72 - 15 * nu - 105 * c2) + 15 * c4**2 * (5 - 7 * c2)),
              "tt": q * a3 * (9 - 15 * nu - 12 * c2 - 15 * c4 * (1 - 2 * nu - c2)),
              "zr": q * RADIUS**3 * x[:, 2] * r / big_r**5 * (-3 * (19 - 5 * nu) + 60 * c2 + 15 * c4 * (5 - 7 * c2))}
    zz = 1 - q * a3 * (38 - 10 * nu - 24 * c2 - c4 * (117 - 15 * nu - 120 * c2) + 15 * c4**2 * (5 - 7 * c2))
    for key in expect:
        np.testing.assert_allclose(comp[key], expect[key], atol=EPS)  # independent source (solids4foam)
    np.testing.assert_allclose(sigma[:, 2, 2], zz, atol=EPS)


def test_cavity_surface_displacements():
    nu = 0.3
    m = cavity(nu)
    unit = LOAD * RADIUS / m.shear_modulus
    u_pole = m.displacement(at(m, pole=True))[0, 2] / unit
    u_eq = m.displacement(at(m, equator=True))[0, 0] / unit
    np.testing.assert_allclose(u_pole, 3 * (1 - nu) * (9 + 5 * nu) / (4 * (1 + nu) * (7 - 5 * nu)), rtol=EPS)
    np.testing.assert_allclose(u_eq, -3 * (1 - nu) * (1 + 5 * nu) / (4 * (1 + nu) * (7 - 5 * nu)), rtol=EPS)
    assert_printed(u_pole, "0.771")
    assert_printed(LOAD * RADIUS / YOUNG / unit, "0.385")  # the same point without the cavity


def test_cavity_equator_and_axis_profiles_match_the_closed_forms_and_the_field():
    nu, rho = 0.3, np.linspace(1.0, 6.0, 41)
    m = cavity(nu)
    eq, ax, d = m.equator_profile(rho), m.axis_profile(rho), 7 - 5 * nu
    np.testing.assert_allclose(eq["axial"], 1 + (4 - 5 * nu) / (2 * d) / rho**3 + 9 / (2 * d) / rho**5, atol=EPS)
    np.testing.assert_allclose(eq["radial"], 6 * (rho**2 - 1) / (d * rho**5), atol=EPS)
    np.testing.assert_allclose(eq["hoop"], 3 * (1 - (2 - 5 * nu) * rho**2) / (2 * d * rho**5), atol=EPS)
    np.testing.assert_allclose(ax["axial"], (rho - 1) * (12 + 12 * rho - d * (rho**2 + rho**3 + rho**4))
                               / (-d * rho**5), atol=EPS)
    np.testing.assert_allclose(ax["lateral"], 3 * (4 - (3 - 5 * nu) * rho**2) / (-2 * d * rho**5), atol=EPS)


# -- 1.2 the shared ansatz: constants, profiles against the field --------------------------------

def test_constants_match_the_table_rows_at_nu_0_3():
    for model, printed in ((cavity(), ("-0.4091", "-0.0909", "-0.4545")), (rigid(), ("0.5308", "0.1", "0.5"))):
        k = model.constants()
        for value, text in zip(k[2:], printed):
            assert_printed(value, text)
    nu = 0.3
    np.testing.assert_allclose(cavity().constants(), (-1 / (7 - 5 * nu), (1 + nu) / (6 * (1 - 2 * nu)),
                               -(6 - 5 * nu) / (2 * (7 - 5 * nu)), -1 / (2 * (7 - 5 * nu)), -5 / (2 * (7 - 5 * nu))),
                               rtol=EPS)  # Lambda = K/(4 mu)
    d = 4 - 5 * nu
    a_rigid = (3 + 19 * nu - 20 * nu**2) / (4 * (1 + nu) * d)
    np.testing.assert_allclose(rigid().constants(), (1 / (2 * d), -1 / 3, a_rigid, 1 / (4 * d), 5 / (4 * d)), rtol=EPS)


@pytest.mark.parametrize("make", [cavity, rigid, elastic, lambda nu, axis: elastic(nu, axis, 0.3 * YOUNG, 0.2)])
@pytest.mark.parametrize("axis", [0, 2])
def test_profiles_equal_the_stress_field_on_their_lines(make, axis):
    m = make(0.3, axis)
    rho = np.array([1.0, 1.1, 1.5, 2.0, 3.0, 7.0])
    lateral, other = (axis + 1) % 3, (axis + 2) % 3
    line = np.zeros((len(rho), 3))
    line[:, lateral] = rho * RADIUS
    sigma, eq = m.stress(line) / LOAD, m.equator_profile(rho)
    for key, (i, j) in {"axial": (axis, axis), "radial": (lateral, lateral), "hoop": (other, other)}.items():
        np.testing.assert_allclose(sigma[:, i, j], eq[key], atol=EPS)
    line = np.zeros((len(rho), 3))
    line[:, axis] = rho * RADIUS
    sigma, ax = m.stress(line) / LOAD, m.axis_profile(rho)
    np.testing.assert_allclose(sigma[:, axis, axis], ax["axial"], atol=EPS)
    np.testing.assert_allclose(sigma[:, lateral, lateral], ax["lateral"], atol=EPS)
    np.testing.assert_allclose(sigma[:, other, other], ax["lateral"], atol=EPS)


# -- 1.3 rigid sphere -----------------------------------------------------------------------------

@pytest.mark.parametrize("nu, pole, tangential, equator", [(0.0, "2.25", "0", "0"), (0.2, "2.00", "0.5", "0"),
                                                            (0.25, "1.9636", "0.6545", "-0.0273"),
                                                            (0.3, "1.9385", "0.8308", "-0.0692"),
                                                            (0.49, "1.987", "1.91", "-0.46")])
def test_rigid_sphere_pole_and_equator_match_the_table(nu, pole, tangential, equator):
    m = rigid(nu)
    top = m.stress(at(m, pole=True))[0] / LOAD
    np.testing.assert_allclose(top[2, 2], 9 * (1 - nu) / ((1 + nu) * (4 - 5 * nu)), rtol=EPS)
    assert_printed(top[2, 2], pole)
    assert_printed(top[0, 0], tangential)
    # tangential strain vanishes on the fixed surface: sigma_xx = nu/(1-nu) sigma_zz = 9nu/((1+nu)(4-5nu))
    np.testing.assert_allclose([top[0, 0], top[1, 1]], 9 * nu / ((1 + nu) * (4 - 5 * nu)), atol=EPS)
    side = m.stress(at(m, equator=True))[0, 2, 2] / LOAD
    np.testing.assert_allclose(side, 3 * nu * (1 - 5 * nu) / (2 * (1 + nu) * (4 - 5 * nu)), atol=EPS)
    assert_printed(side, equator)


def test_rigid_surface_does_not_move_and_its_interior_carries_the_traction():
    for axis in (0, 1, 2):
        for nu in (0.0, 0.3, 0.45):
            m = rigid(nu, axis)
            assert boundary_residual(m) < EPS  # u = 0 on R = a; seen 1e-15
            normal = directions(200, seed=11)
            traction = np.einsum("nij,nj->ni", m.stress(RADIUS * normal), normal)
            np.testing.assert_allclose(traction, normal @ m.interior_stress().T, atol=EPS * LOAD)
            inside = 0.9 * RADIUS * normal
            assert not m.displacement(inside).any() and not m.strain(inside).any()


# -- 1.4 elastic sphere ---------------------------------------------------------------------------

CONTRASTS = [(QUARTZ[0], QUARTZ[1]), (CALCITE[0], CALCITE[1]), (0.1 * YOUNG, 0.25), (YOUNG, 0.1), (3 * YOUNG, 0.45)]


@pytest.mark.parametrize("young_i, nu_i", CONTRASTS)
@pytest.mark.parametrize("axis", [0, 2])
def test_elastic_interior_strain_is_uniform_and_eshelbys(young_i, nu_i, axis):
    nu = 0.3
    m = elastic(nu, axis, young_i, nu_i)
    # the exterior displacement on R = a is exactly a linear field eps x: fit u = G x + c
    x = RADIUS * directions(300, seed=5)
    u = m.displacement(x)
    design = np.hstack([x / RADIUS, np.ones((len(x), 1))])  # scaled columns: a well-conditioned fit
    fit, *_ = np.linalg.lstsq(design, u, rcond=None)
    strain_scale = LOAD / YOUNG
    assert np.abs(design @ fit - u).max() < EPS * strain_scale * RADIUS  # no non-linear part
    g, c = fit[:3].T / RADIUS, fit[3]
    assert np.abs(c).max() < EPS * strain_scale * RADIUS and np.abs(g - g.T).max() < EPS * strain_scale  # no rotation
    # Eshelby's factors, written out here apart from the module
    mu, k = YOUNG / (2 * (1 + nu)), YOUNG / (3 * (1 - 2 * nu))
    mu_i, k_i = young_i / (2 * (1 + nu_i)), young_i / (3 * (1 - 2 * nu_i))
    beta = 2 * (4 - 5 * nu) / (15 * (1 - nu))
    remote = np.full(3, -nu * LOAD / YOUNG)
    remote[axis] = LOAD / YOUNG
    remote = np.diag(remote)
    dev = lambda t: t - np.trace(t) / 3 * np.eye(3)  # noqa: E731
    np.testing.assert_allclose(np.trace(g) / np.trace(remote), (3 * k + 4 * mu) / (3 * k_i + 4 * mu), rtol=1e-12)
    np.testing.assert_allclose(dev(g), dev(remote) / (1 + beta * (mu_i / mu - 1)), atol=1e-12 * strain_scale)
    np.testing.assert_allclose(m.interior_strain(), g, atol=1e-12 * strain_scale)  # the module's Eshelby
    # inside, the displacement is that linear field and the strain is uniform
    inside = 0.95 * RADIUS * directions(50, seed=6) * np.random.default_rng(6).uniform(0, 1, (50, 1))
    np.testing.assert_allclose(m.displacement(inside), inside @ g.T, atol=1e-12 * strain_scale * RADIUS)
    np.testing.assert_allclose(m.strain(inside), np.broadcast_to(g, (50, 3, 3)), atol=1e-12 * strain_scale)
    np.testing.assert_allclose(m.stress(inside)[0], 2 * mu_i * dev(g) + k_i * np.trace(g) * np.eye(3),
                               atol=1e-12 * LOAD)


@pytest.mark.parametrize("young_i, nu_i", CONTRASTS)
def test_elastic_displacement_and_traction_are_continuous(young_i, nu_i):
    for axis in (0, 1, 2):
        m = elastic(0.3, axis, young_i, nu_i)
        assert boundary_residual(m) < EPS  # seen 5e-15
        n = directions(100, seed=9)  # the two branches of displacement() meet on R = a
        outer, inner = m.displacement(RADIUS * (1 + 1e-9) * n), m.displacement(RADIUS * (1 - 1e-9) * n)
        assert np.abs(outer - inner).max() < 1e-8 * LOAD * RADIUS / m.shear_modulus  # O(1e-9) jump of R


def test_elastic_limits_approach_the_cavity_and_the_rigid_sphere():
    x = exterior_points(200, rho=(1.0, 3.0))
    for axis in (0, 2):
        for ratio, limit in ((1e-9, cavity(0.3, axis)), (1e9, rigid(0.3, axis))):
            m = elastic(0.3, axis, ratio * YOUNG, 0.25)
            np.testing.assert_allclose(m.constants(), limit.constants(), atol=1e-8)  # error O(E_i/E) or O(E/E_i)
            np.testing.assert_allclose(m.stress(x) / LOAD, limit.stress(x) / LOAD, atol=1e-8)
            np.testing.assert_allclose(m.displacement(x), limit.displacement(x), atol=1e-8 * LOAD * RADIUS / YOUNG)
        np.testing.assert_allclose(elastic(0.3, axis, 1e9 * YOUNG, 0.25).interior_stress(),
                                   rigid(0.3, axis).interior_stress(), atol=1e-8 * LOAD)
        np.testing.assert_allclose(elastic(0.3, axis, YOUNG, 0.3).constants(), 0.0, atol=1e-16)  # no contrast


def test_elastic_sphere_matches_the_section_1_4_table():
    rows = [(2e9, QUARTZ, ("1.898", "-0.163", "-0.027")), (5e9, QUARTZ, ("1.839", "-0.164", "0.033")),
            (5e9, CALCITE, ("1.834", "-0.136", "0.054")), (10e9, QUARTZ, ("1.750", "-0.166", "0.125"))]
    for young, (young_i, nu_i), printed in rows:
        m = elastic(0.3, 2, young_i, nu_i, young=young)
        inner = m.interior_stress() / LOAD
        values = (inner[2, 2], inner[0, 0], m.equator_profile(1.0)["axial"])
        for value, text in zip(values, printed):
            assert_printed(float(value), text)
        np.testing.assert_allclose(m.axis_profile(1.0)["axial"], inner[2, 2], atol=EPS)  # = pole, matrix side
        np.testing.assert_allclose(m.equator_profile(1.0)["radial"], inner[0, 0], atol=EPS)  # = equator sigma_rr
    energy = {(5e9, QUARTZ): "2.51", (5e9, CALCITE): "2.50", (10e9, QUARTZ): "2.28"}
    for (young, (young_i, nu_i)), text in energy.items():
        assert_printed(elastic(0.3, 2, young_i, nu_i, young=young).stress_concentration("pole").energy, text)
    # docs/theory_specimens.md prints 2.68 for quartz in 2 GPa: 2.6748 rounded twice (2.67 once)
    slip = elastic(0.3, 2, *QUARTZ, young=2e9).stress_concentration("pole").energy
    assert slip == pytest.approx(2.6748, abs=1e-4)
    assert_printed(slip, "2.68", units=1.0)
    r = rigid(0.3)
    assert r.interior_stress()[2, 2] / LOAD == pytest.approx(126 / 65, rel=EPS)  # = 1.93846, printed 1.939
    for value, text, units in zip((r.interior_stress()[2, 2] / LOAD, r.interior_stress()[0, 0] / LOAD,
                                   r.equator_profile(1.0)["axial"], r.stress_concentration("pole").energy),
                                  ("1.939", "-0.162", "-0.069", "2.79"), (1.0, 0.5, 0.5, 0.5)):
        assert_printed(float(value), text, units)
    assert_printed(youngs_and_poisson(37.0, 44.0)[0], "94.5")
    assert_printed(QUARTZ[1], "0.074")
    assert_printed(youngs_and_poisson(76.8, 32.0)[0], "84.3")
    assert_printed(CALCITE[1], "0.317")


def test_generic_contrasts_of_section_1_4():
    printed = {0.1: ("equator", "1.855"), 0.5: ("equator", "1.347"), 2: ("pole", "1.305"), 5: ("pole", "1.622"),
               10: ("pole", "1.766"), 20: ("pole", "1.848"), 100: ("pole", "1.920")}
    for ratio, (where, text) in printed.items():
        hot = elastic(0.3, 1, ratio * YOUNG, 0.25).stress_concentration()
        assert hot.location == where
        assert_printed(hot.stress, text)


# -- 1.5 hydrostatic load by superposition --------------------------------------------------------

def test_three_axes_superpose_to_the_lame_solutions():
    nu = 0.3
    normal = directions(200, seed=13)
    radii = RADIUS * np.random.default_rng(13).uniform(1.0, 4.0, (200, 1))

    def hydrostatic(make, x):
        return sum(make(nu, axis).stress(x) for axis in (0, 1, 2)) / LOAD

    def radial_and_tangential(sigma):
        rr = np.einsum("ni,nij,nj->n", normal, sigma, normal)
        return rr, (np.trace(sigma, axis1=1, axis2=2) - rr) / 2

    rr, tt = radial_and_tangential(hydrostatic(cavity, normal * radii))
    a3 = (RADIUS / radii[:, 0]) ** 3
    np.testing.assert_allclose(rr, 1 - a3, atol=EPS)
    np.testing.assert_allclose(tt, 1 + a3 / 2, atol=EPS)
    rr, tt = radial_and_tangential(hydrostatic(cavity, normal * RADIUS))
    np.testing.assert_allclose(tt, 1.5, atol=EPS)
    rr, _ = radial_and_tangential(hydrostatic(rigid, normal * RADIUS))
    np.testing.assert_allclose(rr, 3 * (1 - nu) / (1 + nu), atol=EPS)
    assert_printed(rr[0], "1.615")


# -- 1.8 and 1.9 tables ---------------------------------------------------------------------------

@pytest.mark.parametrize("model, where, c_w, k_w, k_eps", [
    (cavity(0.2), "equator", "4.000", "2.000", "2.000"), (cavity(0.25), "equator", "4.026", "2.006", "2.005"),
    (cavity(0.3), "equator", "4.035", "2.009", "2.005"), (rigid(0.2), "pole", "3.600", "1.897", "1.800"),
    (rigid(0.3), "pole", "2.791", "1.671", "1.440"), (elastic(0.3), "pole", "2.514", "1.586", "1.379")])
def test_damage_onset_ratios_of_section_1_8(model, where, c_w, k_w, k_eps):
    hot = model.stress_concentration()
    assert hot.location == where
    for value, text in zip((hot.energy, hot.energy_strain, hot.principal_strain), (c_w, k_w, k_eps)):
        assert_printed(value, text)
    flipped = SphereInMatrix(RADIUS, YOUNG, model.poisson_ratio, -LOAD, axis=0, rigid=model.rigid,
                             inclusion_youngs_modulus=model.inclusion_youngs_modulus,
                             inclusion_poisson_ratio=model.inclusion_poisson_ratio)
    assert flipped.stress_concentration() == pytest.approx(hot)  # per unit S, any sign, any axis


def test_decay_table_of_section_1_9():
    rho = np.array([1.5, 2, 3, 4, 5, 6, 8, 10])
    table = {"cavity equator": (cavity().equator_profile(rho)["axial"],
                                "1.175 1.054 1.012 1.004 1.002 1.001 1.0005 1.0002"),
             "cavity axis": (cavity().axis_profile(rho)["axial"], "0.345 0.671 0.891 0.952 0.975 0.986 0.994 0.997"),
             "rigid axis": (rigid().axis_profile(rho)["axial"], "1.673 1.342 1.114 1.050 1.026 1.015 1.006 1.003")}
    for name, (values, printed) in table.items():
        for r, value, text in zip(rho, values, printed.split()):
            slip = name == "cavity axis" and r == 2  # 59/88 = 0.67045, printed 0.671 (rounded twice)
            assert_printed(value, text, units=1.0 if slip else 0.5)
    assert cavity().axis_profile(2.0)["axial"] == pytest.approx(59 / 88, rel=EPS)


# -- the field formulas: derivatives, equilibrium, far field, axes --------------------------------

MODELS = [cavity(0.3, 0), cavity(0.1, 2), rigid(0.3, 1), rigid(0.45, 2), elastic(0.3, 0),
          elastic(0.2, 2, 0.2 * YOUNG, 0.4)]


def central_gradient(f, x, h):
    """d f / d x_j by the fourth-order central difference (error h^4 f^(5)/30)."""
    out = []
    for j in range(3):
        d = np.zeros(3)
        d[j] = h
        out.append((8 * (f(x + d) - f(x - d)) - (f(x + 2 * d) - f(x - 2 * d))) / (12 * h))
    return np.stack(out, axis=-1)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.kind}-nu{m.poisson_ratio}-axis{m.axis}")
def test_strain_is_the_gradient_and_stress_is_in_equilibrium(model):
    x, h = exterior_points(100, rho=(1.05, 4.0)), 1e-3 * RADIUS  # points >= 0.05a - 2h off the surface
    grad = central_gradient(model.displacement, x, h)
    # truncation h^4 u^(5) ~ 1e-12 * O(10^3) plus rounding eps*u/h ~ 1e-13, relative to S/E
    np.testing.assert_allclose(model.strain(x), (grad + np.swapaxes(grad, 1, 2)) / 2,
                               atol=1e-8 * LOAD / YOUNG)  # seen 3e-11
    dsigma = central_gradient(model.stress, x, h)  # (n, i, j, k) = d sigma_ij / d x_k
    divergence = np.einsum("nijj->ni", dsigma)
    scale = np.abs(dsigma).max()
    assert scale > 0.1 * LOAD / RADIUS  # the stress does vary: the check is not vacuous
    assert np.abs(divergence).max() < 1e-8 * LOAD / RADIUS  # same budget as the strain, times E; seen 1e-10
    strain = model.strain(x)
    nu, mu = model.poisson_ratio, model.shear_modulus
    hooke = 2 * mu * strain + 2 * mu * nu / (1 - 2 * nu) * np.trace(strain, axis1=1, axis2=2)[:, None, None] * np.eye(3)
    np.testing.assert_allclose(model.stress(x), hooke, atol=EPS * LOAD)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.kind}-nu{m.poisson_ratio}-axis{m.axis}")
def test_far_field_is_the_remote_uniaxial_stress(model):
    x = 1e4 * RADIUS * directions(50, seed=17)
    remote = np.zeros((3, 3))
    remote[model.axis, model.axis] = LOAD
    np.testing.assert_allclose(model.stress(x), np.broadcast_to(remote, (50, 3, 3)), atol=1e-11 * LOAD)  # rho^-3
    uniform = np.full(3, -model.poisson_ratio / YOUNG)
    uniform[model.axis] = 1.0 / YOUNG
    far = LOAD * x * uniform
    np.testing.assert_allclose(model.displacement(x), far, atol=1e-11 * np.abs(far).max())  # relative rho^-3


@pytest.mark.parametrize("make", [cavity, rigid, elastic])
def test_the_loading_axes_are_rotations_of_each_other(make):
    x = np.vstack([exterior_points(100), 0.8 * RADIUS * directions(20)])
    cyclic = [1, 2, 0]  # axis 0's local coordinates (y, z, x) are axis 2's global ones
    m0, m1, m2 = make(0.3, 0), make(0.3, 1), make(0.3, 2)
    np.testing.assert_allclose(m2.displacement(x[:, cyclic]), m0.displacement(x)[:, cyclic], rtol=1e-14, atol=0)
    np.testing.assert_allclose(m2.stress(x[:, cyclic]), m0.stress(x)[:, cyclic][:, :, cyclic], atol=EPS * LOAD)
    swap = [0, 2, 1]  # a reflection x_1 <-> x_2 takes the axis-1 field to the axis-2 one
    np.testing.assert_allclose(m2.stress(x[:, swap]), m1.stress(x)[:, swap][:, :, swap], atol=EPS * LOAD)
    angle = 0.7  # any rotation about the loading axis leaves the field unchanged (axisymmetry)
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    np.testing.assert_allclose(m2.stress(x @ rot.T), rot @ m2.stress(x) @ rot.T, atol=EPS * LOAD)
    assert m0.stress([[1e3 * RADIUS, 0, 0]])[0, 0, 0] == pytest.approx(LOAD, rel=1e-8)  # axis 0 loads along x


def test_a_wrong_constant_is_caught(monkeypatch):
    """Each boundary check fails for a sign flip or a 1% error in any of A, B, C."""
    true = SphereInMatrix.constants
    for make in (cavity, rigid, elastic):
        for index in (2, 3, 4):
            for factor in (-1.0, 1.01):
                def wrong(self, index=index, factor=factor):
                    k = list(true(self))
                    k[index] *= factor
                    return Constants(*k)

                monkeypatch.setattr(SphereInMatrix, "constants", wrong)
                assert boundary_residual(make()) > 1e-3, (make.__name__, index, factor)
                monkeypatch.setattr(SphereInMatrix, "constants", true)


# -- parameters -----------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, field", [
    (dict(radius=0.0), "radius"), (dict(youngs_modulus=-1.0), "youngs_modulus"),
    (dict(poisson_ratio=0.5), "poisson_ratio"),
    (dict(remote_stress=float("nan")), "remote_stress"), (dict(axis=3), "axis"), (dict(axis=True), "axis"),
    (dict(axis=2.0), "axis"),
    (dict(inclusion_youngs_modulus=1e9), "inclusion_poisson_ratio"),
    (dict(inclusion_youngs_modulus=1e9, inclusion_poisson_ratio=0.2, rigid=True), "rigid"),
    (dict(inclusion_youngs_modulus=0.0, inclusion_poisson_ratio=0.2), "inclusion_youngs_modulus"),
    (dict(inclusion_youngs_modulus=1e9, inclusion_poisson_ratio=-1.0), "inclusion_poisson_ratio")])
def test_bad_parameters_are_rejected_by_name(kwargs, field):
    args = dict(radius=RADIUS, youngs_modulus=YOUNG, poisson_ratio=0.3, remote_stress=LOAD) | kwargs
    with pytest.raises(ParameterError, match=field):
        SphereInMatrix(**args)


def test_points_of_any_leading_shape():
    m = elastic()
    grid = RADIUS * np.random.default_rng(3).uniform(-2, 2, (4, 5, 3))
    assert m.displacement(grid).shape == (4, 5, 3) and m.stress(grid).shape == (4, 5, 3, 3)
    np.testing.assert_array_equal(m.stress(grid)[1, 2], m.stress(grid[1, 2][None])[0])
    with pytest.raises(ValueError, match="shape"):
        m.stress(np.zeros((4, 2)))
