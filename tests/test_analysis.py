"""Every measure of warpsph.core.analysis against inputs built by hand, with the expected values worked
out on paper (in the comments), never by calling the code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from warpsph.core.analysis import (PEAK_PROMINENCE, BarRun, bilinear_stress, compare_models, crossing_time, damage_peaks,
                              damage_summary, exact_solution_errors, linear_fit, measure, relative_spread,
                              softening_deviation, strain_integral_ratio, zone_width)

MM = 1.0e-3

# A float64 sum or ratio of a handful of O(1)-scaled numbers: round-off is a few 1e-16 relative.
F64 = 1e-12

# ---- a hand-made bar ------------------------------------------------------------------------------
# 200 stations of 1 mm over a bar 0.2 m long (L = 0.1 m), x = +-0.5 mm ... +-99.5 mm. The material
# is chosen for round numbers: rho = 1000, c = 1000 m/s, E0 = rho c^2 = 1e9 Pa, v = 1 m/s, so
# eps0 = v/c = 1e-3 and sigma0 = rho c v = 1e6 Pa. At t = 1.5 L/c = 1.5e-4 s the two reflected
# (elastic) or unloading (broken) fronts are at |x| = c (t - L/c) = 50 mm.
LENGTH, C, RHO, V = 0.2, 1000.0, 1000.0, 1.0
EPS0, SIGMA0 = V / C, RHO * C * V
X = (np.arange(200) - 99.5) * MM
# support 2.25 mm: 3 supports = 6.75 mm; 2 driven layers of 1 mm: the grip bound is
# 100 - 2 - 6.75 = 91.25 mm. Front clearance 0.2 L = 20 mm: the outer region is 70 < |x| < 91.25 mm,
# the inner one (undamaged bar) 6.75 < |x| < 30 mm. Every bound falls between stations.
SUPPORT, DRIVEN_LAYERS, SPACING = 2.25 * MM, 2, 1.0 * MM


def bar_run(profile=None, centre=None, energy=None, end_time=1.5e-4, youngs_modulus=RHO * C * C,
            eps_t0=0.02, eps_tu=0.06) -> BarRun:
    material = {"youngs_modulus": youngs_modulus, "density": RHO, "initial_failure_strain": eps_t0,
                "critical_failure_strain": eps_tu}
    return BarRun(profile=profile or {}, centre=centre or {}, energy=energy or {},
                  parameters={"length": LENGTH, "end_time": end_time, "velocity": V, "material": material},
                  derived={"wave_speed": C, "support_radius": SUPPORT, "driven_layers_each_end": DRIVEN_LAYERS,
                           "spacing": SPACING})


def exact_elastic_profile() -> dict[str, np.ndarray]:
    """docs/theory_bar_problem.md, 'The 1D bar and its exact solution' at t = 1.5 L/c for an elastic bar: inside |x| < 50 mm
    strain 2 eps0, stress
    2 sigma0, at rest; outside strain eps0, stress sigma0, moving at +-v."""
    inner = np.abs(X) < 50 * MM
    return {"x": X.copy(), "damage": np.zeros_like(X),
            "u_x": np.zeros_like(X),
            "v_x": np.where(inner, 0.0, np.sign(X) * V),
            "strain_xx": np.where(inner, 2 * EPS0, EPS0),
            "stress_xx": np.where(inner, 2 * SIGMA0, SIGMA0)}


def at(x_mm: float) -> int:
    """Index of the station at x_mm [mm]."""
    k = int(np.argmin(np.abs(X - x_mm * MM)))
    assert abs(X[k] - x_mm * MM) < 1e-9
    return k


# ---- zone_width -----------------------------------------------------------------------------------

XS = np.arange(-20, 21) * MM  # 41 stations of 1 mm, x = 0 included
TRIANGLE = 0.8 * np.clip(1.0 - np.abs(XS) / (10 * MM), 0.0, None)  # peak 0.8 at 0, zero from |x| = 10 mm


@pytest.mark.parametrize("threshold, width", [
    (0.4, 10 * MM),    # 0.8 (1 - |x|/10 mm) > 0.4 for |x| < 5 mm: a knot at a station
    (0.62, 4.5 * MM),  # |x| < 10 (1 - 0.62/0.8) = 2.25 mm: between stations 2 (0.64) and 3 (0.56) mm
    (0.2, 15 * MM),    # |x| < 7.5 mm
    (1e-3, 2 * 10 * (1 - 1e-3 / 0.8) * MM),  # |x| < 9.9875 mm
])
def test_zone_width_triangle(threshold, width):
    # D is piecewise linear with its knots at stations, so the linear interpolation is exact
    assert zone_width(XS, TRIANGLE, threshold) == pytest.approx(width, rel=F64)


def test_zone_width_off_centre_asymmetric():
    # 0 up to 2 mm, rising to 1 at 6 mm, falling to 0 at 14 mm: D > 0.25 from 2 + 0.25 * 4 = 3 mm
    # to 6 + 0.75 * 8 = 12 mm
    d = np.interp(XS, [2 * MM, 6 * MM, 14 * MM], [0.0, 1.0, 0.0])
    assert zone_width(XS, d, 0.25) == pytest.approx(9 * MM, rel=F64)


def test_zone_width_adds_separate_zones():
    # the triangle (0.8, half-width 10 mm) and a second one of peak 0.5 at 16 mm, half-width 2 mm:
    # above 0.25, 2 * 10 * (1 - 0.25/0.8) = 13.75 mm plus 2 * 2 * (1 - 0.25/0.5) = 2 mm
    d = TRIANGLE + 0.5 * np.clip(1.0 - np.abs(XS - 16 * MM) / (2 * MM), 0.0, None)
    assert zone_width(XS, d, 0.25) == pytest.approx(15.75 * MM, rel=F64)


def test_zone_width_nothing_above():
    assert zone_width(XS, TRIANGLE, 0.8) == 0.0  # strictly above: the peak itself does not count
    assert zone_width(XS, np.zeros_like(XS), 1e-3) == 0.0
    assert zone_width(XS[:1], np.ones(1), 0.5) == 0.0  # one station: no length


# ---- damage_summary -------------------------------------------------------------------------------

def test_damage_summary_triangle():
    s = damage_summary(XS, TRIANGLE)
    assert set(s) == {"peak_damage", "peak_x", "width_half_peak", "width_above_1e-3"}
    assert s["peak_damage"] == 0.8
    assert s["peak_x"] == 0.0
    assert s["width_half_peak"] == pytest.approx(10 * MM, rel=F64)  # above 0.4: |x| < 5 mm
    assert s["width_above_1e-3"] == pytest.approx(19.975 * MM, rel=F64)  # |x| < 10 (1 - 1e-3/0.8) mm


def test_damage_summary_saturated_plateau():
    # D = 1 at x = 1..4 mm, 0.5 at 0 and 5 mm, 0 elsewhere
    x = np.arange(-3, 9) * MM
    d = np.array([0, 0, 0, 0.5, 1, 1, 1, 1, 0.5, 0, 0, 0], dtype=float)
    s = damage_summary(x, d)
    assert s["peak_damage"] == 1.0
    assert s["peak_x"] == pytest.approx(2.5 * MM, rel=F64)  # middle of 1..4 mm
    # above 0.5 (strictly) from 0 to 5 mm; above 1e-3 from -1 + 0.002 to 6 - 0.002 mm
    assert s["width_half_peak"] == pytest.approx(5 * MM, rel=F64)
    assert s["width_above_1e-3"] == pytest.approx(6.996 * MM, rel=F64)


def test_damage_summary_undamaged():
    s = damage_summary(XS, np.zeros_like(XS))
    assert (s["peak_damage"], s["width_half_peak"], s["width_above_1e-3"]) == (0.0, 0.0, 0.0)


# ---- bilinear_stress and softening_deviation ------------------------------------------------------

def test_bilinear_stress():
    # E0 = 1e9, eps_t0 = 0.02, eps_tu = 0.06: E eps up to 0.02, then E eps_t0 (0.06 - eps) / 0.04,
    # zero from eps_tu on; compression stays linear
    strain = [-0.01, 0.0, 0.01, 0.02, 0.03, 0.04, 0.06, 0.08]
    expected = [-1e7, 0.0, 1e7, 2e7, 1.5e7, 1e7, 0.0, 0.0]
    np.testing.assert_allclose(bilinear_stress(strain, 1e9, 0.02, 0.06), expected, rtol=F64, atol=1e-6)  # atol: zeros


def test_softening_deviation_counts_the_loading_softening_branch_only():
    # E0 eps_t0 = 2e7 Pa is the scale. Bilinear stresses: 0.03 -> 1.5e7, 0.04 -> 1e7, 0.035 -> 1.25e7,
    # 0.045 -> 0.75e7, 0.05 -> 0.5e7.
    strain = np.array([0.0, 0.01, 0.02, 0.03, 0.04, 0.035, 0.045, 0.05, 0.07])
    stress = np.array([0.0,
                       1e7 + 5e6,    # elastic branch: ignored (0.25)
                       2e7 + 8e6,    # at eps_t0 exactly, not above it: ignored (0.4)
                       1.5e7 + 2e6,  # softening, loading: 0.1
                       1e7 - 3e6,    # softening, loading: 0.15, the largest counted
                       0.0,          # unloading (below the running maximum 0.04): ignored (0.625)
                       0.75e7 + 1e6,  # reloading past 0.04: 0.05
                       0.5e7,        # exact
                       1e7])         # beyond eps_tu: ignored (0.5)
    run = bar_run(centre={"t": np.arange(9) * 1e-6, "strain_xx": strain, "stress_xx": stress,
                          "damage": np.zeros(9)}, youngs_modulus=1e9)
    assert softening_deviation(run) == pytest.approx(0.15, rel=F64)


def test_softening_deviation_none_without_the_branch():
    run = bar_run(centre={"t": np.arange(3) * 1e-6, "strain_xx": np.array([0.0, 0.01, 0.015]),
                          "stress_xx": np.array([0.0, 1e7, 1.5e7]), "damage": np.zeros(3)}, youngs_modulus=1e9)
    assert softening_deviation(run) is None


# ---- crossing_time --------------------------------------------------------------------------------

def test_crossing_time_between_samples():
    t = np.arange(5) * 1e-6
    d = np.array([0.0, 0.1, 0.5, 0.2, 0.9])
    # first reaches 0.28 between t = 1 and 2 us: 1 + (0.28 - 0.1) / (0.5 - 0.1) = 1.45 us
    assert crossing_time(t, d, 0.28) == pytest.approx(1.45e-6, rel=F64)
    # 0.7 only after the dip: between 3 us (0.2) and 4 us (0.9): 3 + 0.5 / 0.7 us
    assert crossing_time(t, d, 0.7) == pytest.approx((3 + 0.5 / 0.7) * 1e-6, rel=F64)


def test_crossing_time_at_a_sample_at_the_start_and_never():
    t = np.arange(5) * 1e-6
    assert crossing_time(t, np.array([0.0, 0.28, 0.5, 0.6, 0.7]), 0.28) == 1e-6  # reached exactly at a sample
    assert crossing_time(t, np.full(5, 0.5), 0.28) == 0.0  # already there at the first sample
    assert crossing_time(t, np.array([0.0, 0.1, 0.2, 0.1, 0.27]), 0.28) is None


# ---- exact_solution_errors ------------------------------------------------------------------------

def perturbed_elastic_profile() -> dict[str, np.ndarray]:
    p = exact_elastic_profile()
    # inside the compared regions, one known error per quantity
    p["strain_xx"][at(80.5)] += 0.3 * EPS0        # outer strain: 0.3
    p["stress_xx"][at(-75.5)] -= 0.2 * SIGMA0     # outer stress: 0.2
    p["v_x"][at(-85.5)] = -1.1 * V                # outer speed |v_x| = 1.1 v: 0.1
    p["strain_xx"][at(20.5)] += 0.4 * EPS0        # inner strain: 0.4
    p["stress_xx"][at(-10.5)] += 0.25 * SIGMA0    # inner stress: 0.25
    p["v_x"][at(15.5)] = 0.05 * V                 # inner speed: 0.05
    # decoys outside the regions, ten times larger: 4.5 mm (within 3 supports of the centre),
    # 39.5 mm (within 20 mm of the front), 50.5 mm (at the front), 69.5 mm (just inside the outer
    # region's front clearance), 95.5 mm (the grip)
    for x_mm in (4.5, -39.5, 50.5, -69.5, 95.5):
        k = at(x_mm)
        p["strain_xx"][k] += 10 * EPS0
        p["stress_xx"][k] += 10 * SIGMA0
        p["v_x"][k] += 10 * V
    return p


def test_exact_solution_errors_elastic_bar():
    e = exact_solution_errors(bar_run(profile=perturbed_elastic_profile()))
    assert e["broken"] is False
    np.testing.assert_allclose(e["inner_region"], [6.75 * MM, 30 * MM], rtol=F64)
    np.testing.assert_allclose(e["outer_region"], [70 * MM, 91.25 * MM], rtol=F64)
    # the errors are differences of O(eps0) numbers scaled by eps0: float64 round-off, a few 1e-16
    # of the unperturbed value, relative to perturbations of 0.05 and more
    expected = {"outer_strain_error": 0.3, "outer_stress_error": 0.2, "outer_velocity_error": 0.1,
                "inner_strain_error": 0.4, "inner_stress_error": 0.25, "inner_velocity_error": 0.05}
    assert set(e) == set(expected) | {"inner_region", "outer_region", "broken"}
    for key, value in expected.items():
        assert e[key] == pytest.approx(value, rel=1e-9), key


def test_exact_solution_errors_broken_bar():
    # broken at the centre: the inner region (between the unloading fronts) is stress-free and each
    # half moves outward at 2v
    p = exact_elastic_profile()
    inner = np.abs(X) < 50 * MM
    p["stress_xx"] = np.where(inner, 0.0, SIGMA0)
    p["strain_xx"] = np.where(inner, 0.0, EPS0)
    p["v_x"] = np.where(inner, 2 * V, V) * np.sign(X)
    # D = 1 at +-0.5 mm, 0.5 at +-1.5 mm, 1e-4 (below the 1e-3 of the zone's edge) at +-2.5 mm:
    # the inner region starts 6.75 mm beyond 1.5 mm
    for x_mm, d in ((0.5, 1.0), (1.5, 0.5), (2.5, 1e-4)):
        p["damage"][at(x_mm)] = p["damage"][at(-x_mm)] = d
    p["stress_xx"][at(10.5)] = 0.1 * SIGMA0      # inner stress: 0.1
    p["v_x"][at(-20.5)] = -2.3 * V               # inner speed: 0.3
    p["stress_xx"][at(7.5)] = 5 * SIGMA0         # 7.5 mm: within 6.75 mm of the zone's edge, ignored
    p["v_x"][at(-7.5)] = 0.0
    e = exact_solution_errors(bar_run(profile=p))
    assert e["broken"] is True
    assert "inner_strain_error" not in e  # a broken bar's inner strain has no exact value
    np.testing.assert_allclose(e["inner_region"], [8.25 * MM, 30 * MM], rtol=F64)
    assert e["inner_stress_error"] == pytest.approx(0.1, rel=1e-9)  # float64 differences, as above
    assert e["inner_velocity_error"] == pytest.approx(0.3, rel=1e-9)
    # stations at 8.5 ... 29.5 mm on each side, 44 in all, one of them at 0.1 sigma0: mean 0.1 / 44
    assert e["inner_stress_mean"] == pytest.approx(0.1 / 44, rel=1e-9)  # float64 mean
    assert e["outer_strain_error"] == e["outer_stress_error"] == e["outer_velocity_error"] == 0.0


def test_exact_solution_errors_empty_inner_region_is_nan():
    # at t = 1.1 L/c the fronts are at 10 mm: nothing lies 20 mm inside them
    e = exact_solution_errors(bar_run(profile=exact_elastic_profile(), end_time=1.1e-4))
    assert math.isnan(e["inner_stress_error"]) and math.isnan(e["inner_velocity_error"])
    assert e["inner_region"][1] == pytest.approx(-10 * MM, rel=1e-9)  # c (t - L/c) - 0.2 L, float64


# ---- strain_integral_ratio ------------------------------------------------------------------------

def test_strain_integral_ratio():
    # the exact elastic bar: 100 stations at 2 eps0 and 100 at eps0, 1 mm each: 3e-4 m, the ends'
    # separation 2 v t = 3e-4 m; ratio 1. rel: float64 sum of 200 terms
    assert strain_integral_ratio(bar_run(profile=exact_elastic_profile())) == pytest.approx(1.0, rel=F64)
    # a broken bar whose inner 100 stations read no strain holds a third of it
    p = exact_elastic_profile()
    p["strain_xx"] = np.where(np.abs(X) < 50 * MM, 0.0, EPS0)
    assert strain_integral_ratio(bar_run(profile=p)) == pytest.approx(1.0 / 3.0, rel=F64)


# ---- measure --------------------------------------------------------------------------------------

def test_measure():
    p = exact_elastic_profile()
    # D = 0.4 at +-0.5 mm, 0.2 at +-1.5 mm: peak 0.4 at x = 0, above 0.2 for |x| < 1.5 mm (3 mm),
    # above 1e-3 for |x| < 1.5 + 0.995 mm (4.99 mm); the zone's edge 1.5 mm, not broken
    for x_mm, d in ((0.5, 0.4), (1.5, 0.2)):
        p["damage"][at(x_mm)] = p["damage"][at(-x_mm)] = d
    centre = {"t": np.array([0.0, 1e-5, 2e-5]), "strain_xx": np.array([0.0, 0.001, 0.002]),
              "stress_xx": np.array([0.0, 1e6, 2e6]), "damage": np.array([0.0, 0.2, 0.36])}
    energy = {"t": np.array([0.0, 1e-5, 2e-5]), "external_work": np.array([0.0, 1.0, 4.0]),
              "kinetic": np.array([0.0, 0.5, 1.5]), "elastic": np.array([0.0, 0.4, 2.0]),
              "dissipated": np.array([0.0, 0.1, 1.0])}
    m = measure(bar_run(profile=p, centre=centre, energy=energy))
    assert m["peak_damage"] == 0.4 and m["peak_x"] == pytest.approx(0.0, abs=1e-18)  # mean of +-0.5 mm
    assert m["width_half_peak"] == pytest.approx(3 * MM, rel=F64)
    assert m["width_above_1e-3"] == pytest.approx(4.99 * MM, rel=F64)
    assert m["centre_final_damage"] == 0.36
    assert m["centre_time_to_0.28"] == pytest.approx(1.5e-5, rel=F64)  # 1e-5 + 0.08 / 0.16 * 1e-5
    assert m["softening_deviation"] is None  # the centre never passes eps_t0 = 0.02
    assert m["broken"] is False
    for key in ("outer_strain_error", "outer_stress_error", "outer_velocity_error", "inner_strain_error",
                "inner_stress_error", "inner_velocity_error"):
        assert m[key] == 0.0, key  # the exact profile
    assert "inner_region" not in m and "outer_region" not in m  # lists stay out of the summary
    assert m["strain_integral_ratio"] == pytest.approx(1.0, rel=F64)
    assert m["external_work"] == 4.0
    assert m["dissipated_fraction"] == 0.25  # 1 J of 4 J


def test_measure_without_work_has_no_dissipated_fraction():
    zero = np.zeros(2)
    m = measure(bar_run(profile=exact_elastic_profile(),
                        centre={"t": np.array([0.0, 1e-5]), "strain_xx": zero, "stress_xx": zero, "damage": zero},
                        energy={"t": np.array([0.0, 1e-5]), "external_work": zero, "kinetic": zero,
                                "elastic": zero, "dissipated": zero}))
    assert m["dissipated_fraction"] == 0.0 and m["external_work"] == 0.0
    assert m["centre_time_to_0.28"] is None


# ---- relative_spread and linear_fit ---------------------------------------------------------------

def test_relative_spread():
    assert relative_spread([9e-3, 10e-3, 11e-3]) == pytest.approx(0.1, rel=1e-9)  # 1 mm of a 10 mm mean
    assert relative_spread([1.0, 2.0, 6.0]) == pytest.approx(1.0, rel=F64)  # |6 - 3| / 3
    assert relative_spread([2.0, 2.0, 2.0]) == 0.0
    assert math.isnan(relative_spread([0.0, 0.0]))  # no zone: no mean to scale by, no verdict
    assert math.isnan(relative_spread([9e-3, float("nan"), 11e-3]))  # a moment one bar never reached


def test_linear_fit():
    h = [1e-3, 2e-3, 4e-3]
    a, b = linear_fit(h, [3e-3 + 2.5 * hk for hk in h])  # exactly on a line
    assert a == pytest.approx(3e-3, rel=1e-9) and b == pytest.approx(2.5, rel=1e-9)  # lstsq round-off
    # off a line: mean h 1, mean w 2, slope sum((h-1)(w-2)) / sum((h-1)^2) = (2 + 0 + 3) / 2 = 2.5,
    # intercept 2 - 2.5 = -0.5
    a, b = linear_fit([0.0, 1.0, 2.0], [0.0, 1.0, 5.0])
    assert a == pytest.approx(-0.5, rel=1e-9) and b == pytest.approx(2.5, rel=1e-9)


# ---- compare_models -------------------------------------------------------------------------------

def test_compare_models():
    # 40 stations of 1 mm, x = +-0.5 ... +-19.5 mm; 3 supports = 6.75 mm
    x = (np.arange(40) - 19.5) * MM

    def station(x_mm):
        return int(np.argmin(np.abs(x - x_mm * MM)))

    d1, d2 = np.zeros(40), np.zeros(40)
    for x_mm, a, b in ((0.5, 1.0, 1.0), (1.5, 0.6, 0.5), (2.5, 0.3, 0.3), (3.5, 0.1, 0.05), (4.5, 0.0, 0.01)):
        d1[station(x_mm)] = d1[station(-x_mm)] = a
        d2[station(x_mm)] = d2[station(-x_mm)] = b
    # damaged (either model) out to 4.5 mm: the outside is |x| > 11.25 mm
    u1 = 1e-3 * x  # max |u1| = 1.95e-5 m
    u2 = u1.copy()
    u2[station(15.5)] += 3.9e-7  # outside: 0.02 of max |u1|
    u2[station(3.5)] += 1e-5     # inside the damaged zone: ignored
    s1, s2 = np.full(40, SIGMA0), np.full(40, SIGMA0)
    s2[station(-12.5)] = 1.05 * SIGMA0  # outside: 0.05
    s2[station(9.5)] = 3.0 * SIGMA0     # 9.5 mm is not 6.75 mm clear of 4.5 mm: ignored
    s2[station(0.5)] = 0.0

    def run(d, u, s, centre_stress):
        n = len(centre_stress)
        return bar_run(profile={"x": x, "damage": d, "u_x": u, "v_x": np.zeros(40), "strain_xx": np.zeros(40),
                                "stress_xx": s},
                       centre={"t": np.arange(n) * 1e-6, "strain_xx": np.zeros(n), "stress_xx": np.asarray(centre_stress),
                               "damage": np.zeros(n)}, youngs_modulus=1e9)

    # E0 eps_t0 = 2e7 Pa; model 2's history is one step longer (its last step has no partner)
    m1 = run(d1, u1, s1, [0.0, 1e7, 2e7, 5e6])
    m2 = run(d2, u2, s2, [0.0, 1e7, 1.6e7, 5e6, 3e6])
    r = compare_models(m1, m2)
    assert r["centre_stress_gap"] == pytest.approx(0.2, rel=1e-9)  # 4e6 / 2e7; float64 differences
    assert r["outside_displacement_gap"] == pytest.approx(0.02, rel=1e-6)  # 3.9e-7 added to ~1e-5: 1e-16 / 4e-7
    assert r["outside_stress_gap"] == pytest.approx(0.05, rel=1e-9)
    # 0 < D1 < 1 at +-1.5, +-2.5, +-3.5 mm; model 2 not lower at +-2.5 mm (equal)
    assert r["partially_damaged_stations"] == 6
    assert r["stations_where_model2_not_lower"] == 2
    assert r["peak_model1"] == 1.0 and r["peak_model2"] == 1.0
    # D1 > 0.5 out to 1.5 + (0.6 - 0.5) / (0.6 - 0.3) mm; D2 > 0.5 out to 0.5 + (1 - 0.5) / (1 - 0.5) mm
    assert r["width_above_half_model1"] == pytest.approx(2 * (1.5 + 1 / 3) * MM, rel=F64)
    assert r["width_above_half_model2"] == pytest.approx(3 * MM, rel=F64)


# ---- damage_peaks ---------------------------------------------------------------------------------

XP = np.arange(-30, 31) * MM  # 61 stations of 1 mm


def test_peak_prominence_default():
    assert PEAK_PROMINENCE == 0.05


def test_damage_peaks_two_peaks_of_known_prominence():
    # 0.8 at -10 mm and 0.5 at +12 mm, a col of 0.2 at 2 mm between them, 0 from |x| = 25 mm:
    # the first's prominence is 0.8 (no higher point: down to the ends, 0), the second's
    # 0.5 - max(0.2, 0) = 0.3 (its nearest higher point is on the first's flank, beyond the col)
    d = np.interp(XP, np.array([-25, -10, 2, 12, 25]) * MM, [0.0, 0.8, 0.2, 0.5, 0.0])
    p = damage_peaks(XP, d)
    assert set(p) == {"peak_count", "largest_peak_x", "peaks_x", "peaks_damage"}
    assert p["peak_count"] == 2 and isinstance(p["peak_count"], int)
    np.testing.assert_allclose(p["peaks_x"], [-10 * MM, 12 * MM], rtol=F64)
    np.testing.assert_allclose(p["peaks_damage"], [0.8, 0.5], rtol=F64)  # np.interp at knots
    assert p["largest_peak_x"] == pytest.approx(-10 * MM, rel=F64)  # the highest, off centre
    # the second peak's prominence is 0.3, not its height 0.5: it goes between 0.29 and 0.31
    assert damage_peaks(XP, d, prominence=0.29)["peak_count"] == 2
    assert damage_peaks(XP, d, prominence=0.31)["peaks_x"] == [pytest.approx(-10 * MM, rel=F64)]


def test_damage_peaks_saturated_plateau_counts_once_at_its_middle():
    # D = 1 over -2..3 mm (six stations), falling to 0 at -8 and +9 mm
    d = np.interp(XP, np.array([-8, -2, 3, 9]) * MM, [0.0, 1.0, 1.0, 0.0])
    p = damage_peaks(XP, d)
    assert p["peak_count"] == 1
    assert p["peaks_x"] == [pytest.approx(0.5 * MM, rel=F64)]  # middle of -2 and 3 mm
    assert p["peaks_damage"] == [1.0]
    assert p["largest_peak_x"] == pytest.approx(0.5 * MM, rel=F64)
    # values within 1e-6 of each other are one plateau: float32 round-off of D = 1 is 6e-8
    d2 = d.copy()
    d2[28:34] = [1.0, 1 - 5e-7, 1.0, 1 - 3e-7, 1 - 9e-7, 1.0]  # stations -2..3 mm
    p2 = damage_peaks(XP, d2)
    assert p2["peak_count"] == 1 and p2["peaks_x"] == [pytest.approx(0.5 * MM, rel=F64)]


def test_damage_peaks_two_plateaus_at_one():
    # two separate saturated zones, -6..-4 mm and 3..7 mm, with D = 0.3 between: neither is higher
    # than the other, so each one's minima run to the profile's ends (0): two peaks of prominence 1.
    # Largest: equal heights, and -5 and 5 mm equally near x = 0, so the lower x
    d = np.interp(XP, np.array([-12, -6, -4, -1, 0, 3, 7, 13]) * MM, [0.0, 1.0, 1.0, 0.3, 0.3, 1.0, 1.0, 0.0])
    p = damage_peaks(XP, d)
    assert p["peak_count"] == 2
    np.testing.assert_allclose(p["peaks_x"], [-5 * MM, 5 * MM], rtol=F64)
    assert p["peaks_damage"] == [1.0, 1.0]
    assert p["largest_peak_x"] == pytest.approx(-5 * MM, rel=F64)


@pytest.mark.parametrize("bump, counted", [(0.049, False), (0.051, True)])
def test_damage_peaks_prominence_just_under_and_over_the_threshold(bump, counted):
    # a triangle of 1 at 0 falling to 0 at +-20 mm (1 - |x|/20 mm: 0.6, 0.55, 0.5, 0.45, 0.4 at
    # 8..12 mm); at 11 mm the flank is raised to 0.5 + bump, a local maximum over the col of 0.5
    # at 10 mm. Its nearest higher point to the left is 9 mm (0.55) for bump 0.049 and 8 mm (0.6)
    # for 0.051, the col 0.5 either way; to the right the profile falls to 0. Prominence = bump.
    d = np.clip(1.0 - np.abs(XP) / (20 * MM), 0.0, None)
    d[np.argmin(np.abs(XP - 11 * MM))] = 0.5 + bump
    p = damage_peaks(XP, d)
    if counted:
        assert p["peak_count"] == 2
        np.testing.assert_allclose(p["peaks_x"], [0.0, 11 * MM], atol=1e-15)  # stations from arange * 1e-3
        np.testing.assert_allclose(p["peaks_damage"], [1.0, 0.551], rtol=F64)
    else:
        assert p["peak_count"] == 1 and p["peaks_damage"] == [1.0]
    assert p["largest_peak_x"] == pytest.approx(0.0, abs=1e-15)


def test_damage_peaks_off_centre_and_ties():
    # one peak off centre, asymmetric flanks
    d = np.interp(XP, np.array([20, 23, 27]) * MM, [0.0, 0.7, 0.0])
    p = damage_peaks(XP, d)
    assert p["peak_count"] == 1 and p["largest_peak_x"] == pytest.approx(23 * MM, rel=F64)
    # two of equal height: the one nearest x = 0 (8 mm, not -15 mm) is the largest
    d = np.interp(XP, np.array([-20, -15, -10, 4, 8, 12]) * MM, [0.0, 0.7, 0.0, 0.0, 0.7, 0.0])
    p = damage_peaks(XP, d)
    assert p["peak_count"] == 2
    assert p["largest_peak_x"] == pytest.approx(8 * MM, rel=F64)
    np.testing.assert_allclose(p["peaks_x"], [-15 * MM, 8 * MM], rtol=F64)
    # a higher peak far from the centre wins over a lower one at the centre
    d = np.interp(XP, np.array([-25, -20, -15, -5, 0, 5]) * MM, [0.0, 0.9, 0.0, 0.0, 0.6, 0.0])
    assert damage_peaks(XP, d)["largest_peak_x"] == pytest.approx(-20 * MM, rel=F64)


def test_damage_peaks_ripple_below_the_prominence_is_one_zone():
    # a zone of slope 0.05 per station with an odd-even ripple of +-0.04 on its flanks: the flank
    # steps alternate -0.03 and +0.13, so each side maximum stands 0.03 above the col beside it
    d = np.clip(1.0 - np.abs(XP) / (20 * MM), 0.0, None)
    d = np.where((d > 0.1) & (d < 0.9), d + 0.04 * (-1.0) ** np.arange(XP.size), d)
    p = damage_peaks(XP, d)
    assert p["peak_count"] == 1 and p["largest_peak_x"] == pytest.approx(0.0, abs=1e-15)
    assert damage_peaks(XP, d, prominence=0.02)["peak_count"] > 1  # the ripple is there: 0.03 > 0.02


def test_damage_peaks_equal_maxima_with_a_shallow_dip_are_one_zone():
    # D = 1 at two stations with a 1e-3 dip between them (more than the plateau tolerance): the
    # right one's prominence is the dip's depth, 1e-3 < 0.05, so one peak, the left one
    x = np.arange(11) * 1e-3
    d = np.array([0, 0.2, 0.6, 0.99, 1.0, 0.999, 1.0, 0.99, 0.6, 0.2, 0])
    p = damage_peaks(x, d)
    assert p["peak_count"] == 1 and p["peaks_x"] == [4e-3]
    # a real second zone beyond a dip of 0.3 still counts
    d2 = np.array([0, 0.2, 0.6, 0.99, 1.0, 0.7, 1.0, 0.99, 0.6, 0.2, 0])
    assert damage_peaks(x, d2)["peak_count"] == 2


def test_damage_peaks_none():
    p = damage_peaks(XP, np.zeros_like(XP))
    assert p == {"peak_count": 0, "largest_peak_x": None, "peaks_x": [], "peaks_damage": []}


def test_damage_peaks_profile_ends_are_not_peaks():
    # documented choice (as scipy.signal.find_peaks): a maximum at the first or last station has
    # no lower neighbour on one side; the one interior peak still counts
    d = np.interp(XP, np.array([-30, -25, 0, 5, 10, 30]) * MM, [0.9, 0.0, 0.0, 0.5, 0.0, 0.0])
    p = damage_peaks(XP, d)
    assert p["peak_count"] == 1 and p["largest_peak_x"] == pytest.approx(5 * MM, rel=F64)


def test_damage_peaks_unsorted_stations():
    d = np.interp(XP, np.array([-25, -10, 2, 12, 25]) * MM, [0.0, 0.8, 0.2, 0.5, 0.0])
    order = np.random.default_rng(3).permutation(XP.size)
    p = damage_peaks(XP[order], d[order])
    np.testing.assert_allclose(p["peaks_x"], [-10 * MM, 12 * MM], rtol=F64)
