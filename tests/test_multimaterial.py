"""Two or more materials in one body: the pair rules of the momentum pass, the non-local average
of the damage pass, a two-material bar in series (patch test) and the momentum of a free
two-material body.

The rules under test (kernels/momentum.py ``pair_constants``, kernels/damage.py
``update_damage_and_stress``):

- a pair of two materials takes the viscosity wave speed c_ij = (c_i + c_j)/2 and the hourglass
  modulus E_ij = 2 E_i E_j / (E_i + E_j); a pair of one material takes that material's own c, E;
  both are scaled by min(E(D_i)/E0_i, E(D_j)/E0_j), each side with its own damage law;
- the non-local strain of a particle whose material can damage averages over the neighbours whose
  material can damage, normalised by their own weight sum sum_j V_j W_ij (by S_i when no neighbour
  is excluded, the same number); a particle whose material cannot damage keeps its own strain and
  D = 0; each particle's D and stress follow its own material's law and constants.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import free_body_model, jittered_lattice, stretch_and_bend
from reference import cubic_spline, pair_geometry
from test_correction import SPACING, SUPPORT
from test_damage import _random_damage_inputs, launch_damage_pass
from test_momentum import pair_forces, random_particles
from warpsph.core.boundary import PrescribedVelocity
from warpsph.core.model import Model
from warpsph.io.params import Material, Numerics
from warpsph.core.problem import Problem
from warpsph.core.recorders import Recorder
from warpsph.core.runner import Simulation, run
from warpsph.scenarios.bar import BarParameters, build_geometry
from warpsph.core.solver import Solver

# Two materials that differ in every constant a pair rule reads: E0 (70.8 vs 25 GPa), density,
# Poisson's ratio (so the P-wave speeds are 6758 and 3333 m/s) and damage law (beta = 0 vs 2.33).
STIFF = Material()  # Table 1, damage model 1
SOFT = Material(youngs_modulus=25e9, density=2700.0, poisson_ratio=0.25, damage_model="2",
                initial_failure_strain=0.015, critical_failure_strain=0.05)


def beta(material: Material) -> float:
    """beta of eq. (9): 0 for model 1 (and for no damage law), eps_tu/eps_t0 - 1 for model 2."""
    return material.critical_failure_strain / material.initial_failure_strain - 1.0 \
        if material.damage_model == "2" else 0.0


def stiffness_ratio(damage, ids, table) -> np.ndarray:
    """E(D)/E0 = (1 - D)/(1 + beta D) of each particle with its own material's beta, float64."""
    b = np.array([beta(m) for m in table])[ids]
    return (1.0 - damage) / (1.0 + b * damage)


def closed_form_damage(eps, ids, table) -> np.ndarray:
    """D(eps) of eqs. (12a)/(12b) with each particle's own material (0 for no damage law), float64."""
    out = np.zeros_like(eps)
    for k, m in enumerate(table):
        mine = ids == k
        if m.damage_model == "none":
            continue
        e, t0, tu = eps[mine], m.initial_failure_strain, m.critical_failure_strain
        with np.errstate(divide="ignore"):
            d = (1 / e - 1 / t0) / (1 / tu - 1 / t0) if m.damage_model == "1" else (e - t0) / (tu - t0)
        out[mine] = np.where(e <= t0, 0.0, np.where(e >= tu, 1.0, np.clip(d, 0.0, 1.0)))
    return out


# ---- 1. momentum pass: the two-material pair rule --------------------------------------------

def pair_rule(ids, table, rule):
    """(c_ij, E_ij) for every pair, float64. rule "documented": own values within a material,
    mean speed and harmonic-mean modulus across; "own_i": particle i's own c and E for every pair
    (a wrong rule, not symmetric in i and j); "arithmetic": the arithmetic mean modulus across (a
    wrong rule that is symmetric)."""
    c = np.array([m.p_wave_speed for m in table])[ids]
    e = np.array([m.youngs_modulus for m in table])[ids]
    same = ids[:, None] == ids[None, :]
    c_i, e_i = np.broadcast_to(c[:, None], same.shape), np.broadcast_to(e[:, None], same.shape)
    if rule == "own_i":
        return c_i, e_i
    mean_c = 0.5 * (c[:, None] + c[None, :])
    mixed_e = 2.0 * e[:, None] * e[None, :] / (e[:, None] + e[None, :]) if rule == "documented" \
        else 0.5 * (e[:, None] + e[None, :])
    return np.where(same, c_i, mean_c), np.where(same, e_i, mixed_e)


def pair_intact(damage, ids, table, own_law_only=False):
    """min(E(D_i)/E0_i, E(D_j)/E0_j); with own_law_only (a wrong rule), i's law for both sides."""
    ratio = stiffness_ratio(damage, ids, table)
    if not own_law_only:
        return np.minimum(ratio[:, None], ratio[None, :])
    b = np.array([beta(m) for m in table])[ids]
    ratio_j_by_i = (1.0 - damage[None, :]) / (1.0 + b[:, None] * damage[None, :])
    return np.minimum(ratio[:, None], ratio_j_by_i)


def viscous_reference(x, velocities, masses, densities, damage, ids, table, alpha, rule="documented",
                      own_law_only=False):
    """a_i = -sum_j k_ij m_j Pi_ij gradW_ij, Pi_ij = -alpha c_ij mu_ij / ((rho_i + rho_j)/2),
    mu_ij = l v_ij.x_ij / (r^2 + 0.01 l^2), l = support/2 (kernels/momentum.py), float64."""
    length = 0.5 * SUPPORT
    x_ij, r, inside, _, grad = pair_geometry(x, SUPPORT)
    v_ij = velocities[:, None, :] - velocities[None, :, :]
    mu = length * np.einsum("ija,ija->ij", v_ij, x_ij) / (r**2 + 0.01 * length**2)
    c_ij, _ = pair_rule(ids, table, rule)
    pi = -alpha * c_ij * mu / (0.5 * (densities[:, None] + densities[None, :]))
    pair = pair_intact(damage, ids, table, own_law_only) * masses[None, :] * pi * inside
    return -np.einsum("ij,ija->ia", pair, grad)  # grad is zero for j = i


def hourglass_reference(reference, x, masses, densities, shepard, deformation, damage, ids, table, gamma,
                        rule="documented", own_law_only=False):
    """a_i = -sum_j k_ij gamma E_ij V_j / rho_i w_ij delta_ij / |X_ji|^2 x_ji/|x_ji| with
    delta_ij = ((F_i + F_j) X_ji / 2 - x_ji) . x_ji/|x_ji|, w_ij = 2 W_ij / (N_i + N_j),
    N_i = S_i - V_i W(0) (kernels/momentum.py), float64."""
    n = x.shape[0]
    volumes = masses / densities
    x_ij, r, inside, w, _ = pair_geometry(x, SUPPORT)
    share = shepard - volumes * cubic_spline(0.0, SUPPORT)
    big_x = reference[None, :, :] - reference[:, None, :]  # X_ji = X_j - X_i
    neighbour = inside & ~np.eye(n, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        bond = np.where(neighbour[..., None], -x_ij / r[..., None], 0.0)
    predicted = 0.5 * np.einsum("ijab,ijb->ija", deformation[:, None] + deformation[None, :], big_x)
    delta = np.einsum("ija,ija->ij", predicted + x_ij, bond)
    weight = 2.0 * w / (share[:, None] + share[None, :])
    _, e_ij = pair_rule(ids, table, rule)
    stiffness = gamma * e_ij / np.maximum(np.einsum("ija,ija->ij", big_x, big_x), 1e-30)
    pair = pair_intact(damage, ids, table, own_law_only) * stiffness * volumes[None, :] / densities[:, None] \
        * weight * delta
    return -np.einsum("ij,ija->ia", pair * neighbour, bond)


def two_material_particles(rng):
    """random_particles of tests/test_momentum.py (a jittered 6 x 5 x 4 block, per-particle masses,
    densities and damage, three broken particles) with a random material_id over STIFF and SOFT."""
    x, masses, densities, damage = random_particles(rng)
    ids = rng.integers(0, 2, x.shape[0]).astype(np.int32)
    return x, masses, densities, damage, ids


def test_two_material_viscosity_matches_the_pair_rule(device, rng):
    """Monaghan's viscosity between particles of two materials: the pair's wave speed is the mean
    (c_i + c_j)/2 across materials and the material's own c within one, and its remaining
    stiffness is min(E(D_i)/E0_i, E(D_j)/E0_j), each side with its own damage law (model 1 and
    model 2 give different E(D) at the same D). The pair terms stay antisymmetric, so the pass
    exchanges no net momentum."""
    table = [STIFF, SOFT]
    x, masses, densities, damage, ids = two_material_particles(rng)
    n = x.shape[0]
    velocities = (rng.normal(size=(n, 3)) * 10.0).astype(np.float32).astype(np.float64)
    alpha = 0.5
    a = pair_forces(device, x, masses=masses, densities=densities, velocities=velocities, damage=damage,
                    viscosity=alpha, table=table, material_id=ids)
    expected = viscous_reference(x, velocities, masses, densities, damage, ids, table, alpha)

    _, _, inside, _, _ = pair_geometry(x, SUPPORT)
    mixed = inside & (ids[:, None] != ids[None, :])
    assert mixed.sum() > 0.3 * (inside.sum() - n)  # a random id: a third or more of the pairs are mixed
    scale = np.abs(expected).max()
    assert scale > 1e7  # alpha c |v| / l is ~4e7 m/s^2: the test sees the term
    tolerance = 5e-6 * scale  # float32 pair terms (~30 per particle, ~8 rounded factors each): measured 2.0e-7
    np.testing.assert_allclose(a, expected, rtol=0, atol=tolerance)
    # antisymmetric pair terms: sum_i m_i a_i vanishes to float32 round-off of the gross sum
    gross = (masses[:, None] * np.abs(a)).sum(axis=0)
    assert np.all(np.abs((masses[:, None] * a).sum(axis=0)) < 1e-5 * gross)

    # the test discriminates: i's own c for every pair, or i's damage law on both sides, is far off
    own = viscous_reference(x, velocities, masses, densities, damage, ids, table, alpha, rule="own_i")
    assert np.abs(a - own).max() > 1000 * tolerance  # measured 3.1e4 times the tolerance
    law = viscous_reference(x, velocities, masses, densities, damage, ids, table, alpha, own_law_only=True)
    assert np.abs(a - law).max() > 1000 * tolerance  # measured 1.9e4 times the tolerance
    # and the own-c rule is not antisymmetric: its pairs leave a net force (measured 2.8e-2 of the
    # gross; 5e-3 to 7e-2 over other seeds), a hundred times the round-off bound above
    assert np.abs((masses[:, None] * own).sum(axis=0)).max() > 1e-3 * gross.max()


def test_two_material_hourglass_force_matches_the_pair_rule(device, rng):
    """Ganzenmueller's hourglass force between particles of two materials: the pair's modulus is
    the harmonic mean 2 E_i E_j / (E_i + E_j) across materials (two half-bonds in series) and the
    material's own E within one, for random non-affine displacements of 1% dx and random F_i,
    scaled by the remaining stiffness of each side's own law. Momentum is exchanged in pairs only."""
    table = [STIFF, SOFT]
    reference, masses, densities, damage, ids = two_material_particles(rng)
    n = reference.shape[0]
    x = (reference + rng.normal(size=reference.shape) * 1e-2 * SPACING).astype(np.float32).astype(np.float64)
    deformation = (np.eye(3) + rng.normal(size=(n, 3, 3)) * 1e-2).astype(np.float32).astype(np.float64)
    _, _, _, w, _ = pair_geometry(x, SUPPORT)
    shepard = (w * (masses / densities)[None, :]).sum(axis=1).astype(np.float32).astype(np.float64)
    gamma = 1.0
    a = pair_forces(device, x, masses=masses, densities=densities, shepard=shepard, damage=damage,
                    deformation=deformation, reference=reference, hourglass=gamma, table=table, material_id=ids)
    expected = hourglass_reference(reference, x, masses, densities, shepard, deformation, damage, ids, table, gamma)

    scale = np.abs(expected).max()
    assert scale > 1e8  # E0 * 1% strain / (rho dx) is ~4e8 m/s^2: the test sees the term
    # float32 delta: a difference of ~1e-3 m offsets that leaves ~1e-5 m, each offset carrying up
    # to ~5e-10 m of position round-off (as in tests/test_momentum.py): measured 2.5e-6 of the largest
    tolerance = 5e-5 * scale
    np.testing.assert_allclose(a, expected, rtol=0, atol=tolerance)
    gross = (masses[:, None] * np.abs(a)).sum(axis=0)
    assert np.all(np.abs((masses[:, None] * a).sum(axis=0)) < 1e-5 * gross)  # float32 sums, different orders

    # the test discriminates: i's own E for every pair, or the arithmetic mean across, is far off
    own = hourglass_reference(reference, x, masses, densities, shepard, deformation, damage, ids, table, gamma,
                              rule="own_i")
    assert np.abs(a - own).max() > 1000 * tolerance  # measured 1.6e4 times the tolerance
    arithmetic = hourglass_reference(reference, x, masses, densities, shepard, deformation, damage, ids, table,
                                     gamma, rule="arithmetic")
    assert np.abs(a - arithmetic).max() > 300 * tolerance  # measured 5.2e3 times the tolerance
    law = hourglass_reference(reference, x, masses, densities, shepard, deformation, damage, ids, table, gamma,
                              own_law_only=True)
    assert np.abs(a - law).max() > 300 * tolerance  # measured 3.5e3 times the tolerance


# ---- 2. damage pass: the non-local average across phases --------------------------------------

# A matrix of damage model 1, a second damageable phase of model 2 with its own thresholds and
# elastic constants, and an elastic inclusion with no damage law.
MATRIX = Material(poisson_ratio=0.25)
SECOND = Material(youngs_modulus=30e9, density=2400.0, poisson_ratio=0.1, damage_model="2",
                  initial_failure_strain=0.015, critical_failure_strain=0.05)
INCLUSION = Material(youngs_modulus=200e9, density=7800.0, poisson_ratio=0.3, damage_model="none")


def mixed_phase_inputs(rng):
    """A jittered 8 x 6 x 5 block: lattice x index < 3 is the inclusion (id 2), the rest matrix
    (id 0) with lattice y index >= 3 the second phase (id 1); the inclusion, stiff, carries a tenth
    of the equivalent strain and no old damage (it has never damaged)."""
    x = jittered_lattice(rng, shape=(8, 6, 5), spacing=SPACING)
    n = x.shape[0]
    index = np.round(x / SPACING).astype(int)  # jitter <= 0.15 dx: rounding recovers the lattice index
    ids = np.where(index[:, 0] < 3, 2, np.where(index[:, 1] >= 3, 1, 0)).astype(np.int32)
    equivalent, strain, deformation, old, allowed = _random_damage_inputs(rng, n, damaged_fraction=0.3)
    equivalent = np.where(ids == 2, 0.1 * equivalent, equivalent)
    old = np.where(ids == 2, 0.0, old)
    return x, ids, equivalent, strain, deformation, old, allowed


def nonlocal_reference(x, ids, table, equivalent, old, mode, everyone=False):
    """The non-local strain of kernels/damage.py in float64. mode "strain": sum_j V_j eps_j W_ij /
    sum_j V_j W_ij over the neighbours j (self included) whose material can damage; "energy": the
    same average of (eps_j / (1 + beta_j D_j))^2, its square root times (1 + beta_i D_i). A particle
    whose material cannot damage keeps eps_i. everyone (the one-material rule, wrong across
    phases): every neighbour, normalised by S_i, and every particle averaged."""
    _, _, _, w, _ = pair_geometry(x, SUPPORT)
    weights = w * SPACING**3  # V_j = m_j / rho_j = dx^3 in launch_damage_pass
    can = np.array([m.damageable for m in table])[ids]
    b = np.array([beta(m) for m in table])[ids]
    taken = weights if everyone else weights * can[None, :]
    value = equivalent if mode == "strain" else (equivalent / (1.0 + b * old)) ** 2
    with np.errstate(invalid="ignore"):  # an inclusion particle with no damageable neighbour: 0/0, not used
        average = (taken * value[None, :]).sum(1) / taken.sum(1)
    if mode == "energy":
        average = (1.0 + b * old) * np.sqrt(average)
    return average if everyone else np.where(can, average, equivalent)


@pytest.mark.parametrize("mode", ["strain", "energy"])
def test_nonlocal_damage_across_phases_matches_the_documented_rule(device, rng, mode):
    """The non-local strain of a damageable particle averages over the damageable neighbours only,
    normalised by their own weight sum: the elastic inclusion's small strain does not dilute the
    matrix beside it. The inclusion keeps its own strain and D = 0. Each particle's D follows its
    own material's law (model 1 or model 2, own thresholds) and its stress its own Lame constants
    scaled by its own E(D)/E0."""
    table = [MATRIX, SECOND, INCLUSION]
    x, ids, equivalent, strain, deformation, old, allowed = mixed_phase_inputs(rng)
    (average, new, pk1, *_), _, _ = launch_damage_pass(device, x, equivalent, strain, deformation, old, allowed,
                                                       None, None, mode, material_id=ids, table=table)
    eps = equivalent.astype(np.float32).astype(np.float64)
    expected = nonlocal_reference(x, ids, table, eps, old, mode)
    # float32 weighted sums of ~40 terms (energy: of squares, then a square root), the tolerance of
    # tests/test_damage.py: measured 4.4e-7 (strain) and 2.3e-7 (energy)
    np.testing.assert_allclose(average, expected, rtol=3e-5)
    inclusion = ids == 2
    np.testing.assert_array_equal(average[inclusion], eps.astype(np.float32)[inclusion])  # copied, not averaged

    ref_d = np.where(allowed == 1, np.maximum(old, closed_form_damage(expected, ids, table)), old)
    # the float32 average's 3e-5 through the closed forms' slopes (<= 40 per unit strain here) at
    # eps < 0.07: <= 1e-4; measured 4.1e-7
    np.testing.assert_allclose(new, ref_d, rtol=0, atol=2e-4)
    assert np.all(new[inclusion] == 0.0)
    for k in (0, 1):  # both laws are exercised: partial damage in each damageable phase
        assert np.sum((ids == k) & (new > 0.05) & (new < 0.95)) > 10

    lam = np.array([m.lame_lambda for m in table])[ids]
    mu = np.array([m.shear_modulus for m in table])[ids]
    elastic = lam[:, None, None] * np.trace(strain, axis1=1, axis2=2)[:, None, None] * np.eye(3) \
        + 2 * mu[:, None, None] * strain
    rotation = np.linalg.solve(np.eye(3) + strain, deformation)  # F = V R, strain = V - I
    ref_pk1 = stiffness_ratio(new, ids, table)[:, None, None] * elastic @ rotation
    # float32 products of O(1e9) Pa terms: measured 6.7e-8 of the largest elastic stress
    np.testing.assert_allclose(pk1, ref_pk1, rtol=0, atol=2e-6 * np.abs(elastic).max())

    # the test discriminates: the one-material rule (every neighbour, over S_i) differs at the
    # damageable particles within a support of the inclusion by far more than the tolerance
    _, _, inside, _, _ = pair_geometry(x, SUPPORT)
    interface = (ids != 2) & (inside & (ids[None, :] == 2)).any(axis=1)
    assert interface.sum() > 40
    wrong = nonlocal_reference(x, ids, table, eps, old, mode, everyone=True)
    miss = np.abs(wrong - average)[interface] / np.abs(average[interface])
    # measured: a median of 9.4e-2 (strain) and 5.5e-2 (energy), 3100 and 1800 times the
    # tolerance (the least, 1e-6, where the only inclusion neighbour sits at the support's edge)
    assert np.median(miss) > 300 * 3e-5
    # away from the inclusion the two rules agree (no neighbour excluded: the normaliser is S_i)
    far = (ids != 2) & ~interface
    np.testing.assert_allclose(average[far], wrong[far], rtol=3e-5)  # float32, as above


# ---- 3. patch test: a two-material bar in series -----------------------------------------------

BAR_STATIONS, BAR_LAYERS = 42, 5
"""42 x 5 x 5 particles: an even station count puts the interface at x = 0, between stations 20
and 21, so the two halves are mirror images."""
BAR_SPACING = 1.0e-3
BAR_SUPPORT = 2.1 * BAR_SPACING
GRIP_LAYERS = math.ceil(BAR_SUPPORT / BAR_SPACING)
"""Driven layers at each end: as many as the support spans (3), as the pulled bar has."""
RAMP_TRANSITS, END_TRANSITS, WINDOW_TRANSITS = 3.0, 6.0, 2.0
GAUGE_A = np.arange(7, 17)
"""Stations of the stiff half that are measured: more than two supports from the innermost
driven layer (station 7 is 5 dx from station 2) and from the interface (station 16 is 4.5 dx
from x = 0). Nearer, the time-averaged section stress is off the gauge mean by up to 16%
(nu = 0) and 32% (nu = 0.25) at the 4 stations next to the driven layers and by up to 11% at the
4 around the interface (measured): the driven layers' kernel truncation, and the jump in strain
across the interface (with nu > 0, in lateral contraction as well)."""
GAUGE_B = BAR_STATIONS - 1 - GAUGE_A[::-1]
"""The mirror image in the soft half: stations 25..34."""


class SectionMeans(Recorder):
    """Cross-section means of P_xx [Pa] and strain_xx [-] at every station, averaged over the steps
    from start_time on."""

    def __init__(self, station: np.ndarray, start_time: float):
        self.station, self.start_time = station, start_time
        self.count = np.bincount(station, minlength=BAR_STATIONS).astype(np.float64)
        self.stress, self.strain, self.samples = np.zeros(BAR_STATIONS), np.zeros(BAR_STATIONS), 0

    def after_step(self, sim) -> None:
        if sim.time < self.start_time:
            return
        for total, field in ((self.stress, sim.fields.stress_pk1), (self.strain, sim.fields.strain)):
            xx = field.numpy()[:, 0, 0].astype(np.float64)
            total += np.bincount(self.station, xx, minlength=BAR_STATIONS) / self.count
        self.samples += 1


def series_bar(poisson_ratio: float, velocity: float):
    """The 42 x 5 x 5 bar, x < 0 of material A (Table 1 without damage) and x > 0 of B (half A's
    E0, A's density and nu), its grips pulled at -+velocity along x, ramped over RAMP_TRANSITS wave
    transits, y and z free: (problem, station of each particle, transit time [s])."""
    a = Material(poisson_ratio=poisson_ratio, damage_model="none")
    b = replace(a, youngs_modulus=0.5 * a.youngs_modulus)
    n, m, dx = BAR_STATIONS, BAR_LAYERS, BAR_SPACING
    length = n * dx
    ix, iy, iz = (g.ravel() for g in np.meshgrid(np.arange(n), np.arange(m), np.arange(m), indexing="ij"))
    positions = np.stack([(ix + 0.5) * dx - 0.5 * length, (iy - 0.5 * (m - 1)) * dx, (iz - 0.5 * (m - 1)) * dx], 1)
    # one transit: a bar wave (free sides) through both halves
    transit = 0.5 * length / a.wave_speed + 0.5 * length / b.wave_speed
    ramp = RAMP_TRANSITS * transit
    problem = Problem(
        positions=positions, volumes=np.full(len(positions), dx**3),
        material_id=(positions[:, 0] > 0).astype(np.int32), materials={"A": a, "B": b}, spacing=dx,
        numerics=Numerics(smoothing_length=BAR_SUPPORT), end_time=END_TRANSITS * transit, frames=1,
        groups={"left_grip": np.flatnonzero(ix < GRIP_LAYERS), "right_grip": np.flatnonzero(ix >= n - GRIP_LAYERS)},
        conditions=[PrescribedVelocity("left_grip", (-velocity, None, None), ramp_time=ramp),
                    PrescribedVelocity("right_grip", (velocity, None, None), ramp_time=ramp)])
    return problem, ix, transit


@pytest.mark.parametrize("poisson_ratio", [0.0, 0.25])
def test_two_material_bar_in_series_carries_one_stress(device, poisson_ratio):
    """Patch test of a bimaterial interface: a bar of two halves in series, the right half half as
    stiff, stretched quasi-statically in uniaxial stress (grips pulled along x, sides free, no
    damage). Equilibrium makes the axial stress the same in both halves and uniform along each;
    the axial strain of the soft half is then E_A/E_B = 2 times the stiff half's, whatever nu
    (the same in both); and the stress is what the grips' stretch gives two springs in series,
    sigma = 2 u / (L_A/E_A + L_B/E_B).

    The grips ramp to 0.5 m/s over 3 wave transits (slow enough that the halves load together),
    then hold that rate for 3 more (final strain ~6e-4 in A, ~1.2e-3 in B). The ramp leaves a
    standing wave that swings the B/A stress ratio between 0.997 and 1.022 after the ramp
    (measured) with a period of 1.8-1.9 transits, near the 2 transits of the fundamental of a bar
    held at both grips; the averages run over the last 2 transits, about one such period, so
    that it cancels, and over the 10 interior sections of each half (GAUGE_A, GAUGE_B)."""
    velocity = 0.5
    problem, station, transit = series_bar(poisson_ratio, velocity)
    model = Model.from_problem(problem, device)
    sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit)
    means = SectionMeans(station, problem.end_time - WINDOW_TRANSITS * transit)
    outcome = run(sim, [means])
    assert outcome.status == "completed" and means.samples > 300
    stress, strain = means.stress / means.samples, means.strain / means.samples
    stress_a, stress_b = stress[GAUGE_A].mean(), stress[GAUGE_B].mean()
    strain_a, strain_b = strain[GAUGE_A].mean(), strain[GAUGE_B].mean()

    # measured B/A: 1.0017 (nu = 0) and 1.0008 (nu = 0.25); 1% is five times that, and below the
    # 2.2% that the standing wave gives the unaveraged ratio
    assert stress_b / stress_a == pytest.approx(1.0, abs=1e-2)
    # measured 2.0034 and 2.0017 (at nu = 0 this is the stress ratio again; at 0.25 it is not)
    assert strain_b / strain_a == pytest.approx(2.0, rel=1e-2)
    # uniform along each half: section-to-section scatter that the time average leaves (higher
    # modes of the standing wave, odd-even noise), measured at most 2.6% (nu = 0) and 4.8% (0.25)
    assert np.abs(stress[GAUGE_A] / stress_a - 1).max() < 0.1
    assert np.abs(stress[GAUGE_B] / stress_b - 1).max() < 0.1

    # springs in series: the grips' stretch at the window's midpoint over the compliance of the
    # free length between the driven layers, half of it each side; that length is uncertain by
    # about a support (the innermost driven layers strain too: 2.1 dx of 36 dx, 6%): measured
    # 0.959 and 0.958 of the prediction
    e_a = problem.materials["A"].youngs_modulus
    middle = problem.end_time - 0.5 * WINDOW_TRANSITS * transit
    stretch = 2.0 * velocity * (middle - 0.5 * RAMP_TRANSITS * transit)
    half = 0.5 * (BAR_STATIONS - 2 * GRIP_LAYERS) * BAR_SPACING
    assert stress_a == pytest.approx(stretch / (half / e_a + half / (0.5 * e_a)), rel=0.08)


# ---- 4. momentum of a free two-material body ---------------------------------------------------

FREE_STEPS = 60


@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_free_two_material_bar_conserves_linear_momentum(device, formulation):
    """A free 81 x 3 x 3 bar (support 2h = 2 dx, no condition on any particle), the left half of
    Table 1's material (model 1), the right half half as stiff and 61% denser with damage model 2,
    given the non-uniform velocity of tests/test_conservation.py (a stretch that damages it, a
    bending profile, a drift) and run 60 steps. With no external force sum_i m_i v_i stays what it
    was: every pair term across the interface (stress, viscosity with c_ij, hourglass with E_ij,
    each scaled by the pair's min of the two sides' E(D)/E0) is antisymmetric."""
    a = Material()
    b = replace(a, youngs_modulus=0.5 * a.youngs_modulus, density=2500.0, damage_model="2")
    setup = BarParameters(particles=81, layers=3, velocity=0.0,
                          numerics=Numerics(formulation=formulation, kernel_support="2h"))
    setup.validate()
    x = build_geometry(setup).positions
    ids = (x[:, 0] > 0).astype(np.int32)
    model = free_body_model(x, setup.spacing, None, setup.numerics, device, material_id=ids,
                            materials={"A": a, "B": b})
    dt = setup.numerics.courant * setup.spacing / model.p_wave_speed  # CFL of the faster material
    v0 = stretch_and_bend(x, setup.half_length, setup.length, a)  # damages the centre
    state, spare = model.state(), model.state()
    state.velocities.assign(v0.astype(np.float32))
    solver = Solver(model)
    solver.initialise(state)
    masses = model.masses.numpy().astype(np.float64)
    # each half's masses are its own density's (float32 masses: 6e-8 relative)
    assert masses[ids == 1].mean() / masses[ids == 0].mean() == pytest.approx(2500.0 / 1550.0, rel=1e-6)
    start = state.velocities.numpy().astype(np.float64)
    for _ in range(FREE_STEPS):
        solver.step(state, spare, dt)
        state, spare = spare, state
    end = state.velocities.numpy().astype(np.float64)
    assert np.isfinite(end).all()
    drift = float(np.linalg.norm((masses[:, None] * (end - start)).sum(axis=0)))
    exchanged = float((masses * np.linalg.norm(end - start, axis=1)).sum())
    damage = state.damage.numpy()
    # the stretch damages both halves: both laws' stiffness scaling is exercised
    assert damage[ids == 0].max() > 0.1 and damage[ids == 1].max() > 0.1
    # float32 round-off of per-particle force sums taken in different orders, 60 steps: measured
    # 1.0e-7 (ulsph) and 1.7e-8 (tlsph) of the momentum exchanged (peak D 0.77 in A, 1.0 in B)
    assert drift < 1e-5 * exchanged
