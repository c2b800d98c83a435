"""PCW damage of eqs. (9)-(12): closed forms, bounds, irreversibility, identical stress laws."""

import numpy as np
import pytest
import warp as wp

from dataclasses import replace

from warpsph.kernels.damage import MaterialParams, evaluate_damage_law
from warpsph.core.model import material_params, nonlocal_code
from warpsph.io.params import Material, Numerics

MATERIAL = Material()
EPS_T0, EPS_TU = MATERIAL.initial_failure_strain, MATERIAL.critical_failure_strain


def law(device, model, strain):
    s = wp.array(np.asarray(strain, np.float32), dtype=wp.float32, device=device)
    d = wp.zeros_like(s)
    ratio = wp.zeros_like(s)
    wp.launch(evaluate_damage_law, dim=len(strain), inputs=[s, material_params(replace(MATERIAL, damage_model=model))], outputs=[d, ratio],
              device=device)
    return d.numpy().astype(np.float64), ratio.numpy().astype(np.float64)


STRAINS = np.linspace(0.0, 0.08, 801)


@pytest.mark.parametrize("model", ["1", "2"])
def test_no_damage_below_threshold(device, model):
    d, ratio = law(device, model, STRAINS[STRAINS <= EPS_T0])
    assert np.all(d == 0.0) and np.all(ratio == 1.0)


def test_closed_forms_and_bounds(device):
    d1, _ = law(device, "1", STRAINS)
    d2, _ = law(device, "2", STRAINS)
    e = STRAINS.astype(np.float32).astype(np.float64)
    soft = (e > EPS_T0) & (e < EPS_TU)
    ref1 = (1 / e[soft] - 1 / EPS_T0) / (1 / EPS_TU - 1 / EPS_T0)  # eq. (12a) solved for D
    ref2 = (e[soft] - EPS_T0) / (EPS_TU - EPS_T0)  # eq. (12b) solved for D
    np.testing.assert_allclose(d1[soft], ref1, atol=2e-6)  # float32 evaluation of O(1) quantities
    np.testing.assert_allclose(d2[soft], ref2, atol=2e-6)  # same
    for d in (d1, d2):
        assert np.all((d >= 0) & (d <= 1))
        assert np.all(np.diff(d) >= 0)  # monotone in strain: loading never heals
        assert np.all(d[e >= EPS_TU] == 1.0)
    # the paper's Fig. 6: model 2's D is lower wherever 0 < D < 1 (away from the two ends of the
    # branch, where both round to the same float32 value)
    inner = soft & (d1 > 1e-4) & (d1 < 1 - 1e-4)
    assert inner.sum() > 300 and np.all(d2[inner] < d1[inner])


def test_criterion_holds_at_equality(device):
    """Y(D, eps) = Y_crit(D) on the softening branch, with Y of eq. (10) and Y_crit of eq. (12)."""
    e = np.linspace(EPS_T0 * 1.01, EPS_TU * 0.99, 50)
    e32 = e.astype(np.float32).astype(np.float64)
    e0 = MATERIAL.youngs_modulus
    d1, _ = law(device, "1", e)
    y1 = e0 * e32**2 / 2
    ycrit1 = e0 / (2 * (1 / EPS_T0 + d1 * (1 / EPS_TU - 1 / EPS_T0)) ** 2)
    np.testing.assert_allclose(y1, ycrit1, rtol=1e-5)  # float32 D
    d2, _ = law(device, "2", e)
    beta = EPS_TU / EPS_T0 - 1
    y2 = (1 + beta) * e0 * e32**2 / (2 * (1 + beta * d2) ** 2)
    np.testing.assert_allclose(y2, e0 * EPS_T0 * EPS_TU / 2, rtol=1e-5)  # float32 D


def test_both_models_give_the_same_bilinear_stress(device):
    _, r1 = law(device, "1", STRAINS)
    _, r2 = law(device, "2", STRAINS)
    e = STRAINS.astype(np.float32).astype(np.float64)
    sigma1, sigma2 = r1 * e, r2 * e  # stress / E0
    bilinear = np.where(e <= EPS_T0, e, np.clip(EPS_T0 * (EPS_TU - e) / (EPS_TU - EPS_T0), 0, None))
    np.testing.assert_allclose(sigma1, bilinear, atol=1e-7)  # float32 products of O(eps) terms
    np.testing.assert_allclose(sigma2, sigma1, atol=1e-7)  # same


def launch_damage_pass(device, x, equivalent, strain, deformation, old_damage, allowed, material, model,
                       nonlocal_average="strain", material_id=None, table=None):
    """The damage pass on particles x of one material with damage law ``model``, or of the
    materials ``table`` (a list of Material) indexed by ``material_id``."""
    from test_correction import SPACING, SUPPORT, launch_correction, launch_volumes
    from warpsph.kernels.damage import update_damage_and_stress
    from warpsph.core.model import kernel_params

    n = x.shape[0]
    search, positions, masses, densities, shepard, correction, _ = launch_correction(device, x)
    outputs = [wp.zeros(n, dtype=wp.float32, device=device), wp.zeros(n, dtype=wp.float32, device=device),
               wp.zeros(n, dtype=wp.float32, device=device), wp.zeros(n, dtype=wp.mat33, device=device),
               wp.zeros(n, dtype=wp.mat33, device=device), wp.zeros(n, dtype=wp.mat33, device=device)]

    def arr(a, dtype):
        return wp.array(np.asarray(a, np.float32 if dtype != wp.int32 else np.int32), dtype=dtype, device=device)

    rows = [material_params(m) for m in table] if table is not None else \
        [material_params(replace(material, damage_model=model))]
    materials = wp.array(rows, dtype=MaterialParams, device=device)

    wp.launch(update_damage_and_stress, dim=n, device=device,
              inputs=[search.neighbours, positions, launch_volumes(device, masses, densities)[0], shepard,
                      arr(equivalent, wp.float32),
                      arr(strain, wp.mat33), arr(deformation, wp.mat33), arr(old_damage, wp.float32),
                      arr(allowed, wp.int32), arr(np.zeros(n) if material_id is None else material_id, wp.int32),
                      correction, kernel_params(SUPPORT), materials,
                      nonlocal_code(Numerics(nonlocal_average=nonlocal_average)), 0],
              outputs=outputs)
    host = [o.numpy().astype(np.float64) for o in outputs]
    # non-local strain, D, P, sigma, sigma L, L, and the remaining stiffness E(D)/E0 last
    return [host[0], host[1], host[3], host[4], host[5], correction.numpy().astype(np.float64), host[2]], \
        SPACING, SUPPORT


def expm_skew(w: np.ndarray) -> np.ndarray:
    """The rotation exp(W) of a skew 3x3 matrix W (Rodrigues)."""
    angle = np.sqrt(0.5 * np.sum(w * w))
    if angle == 0.0:
        return np.eye(3)
    k = w / angle
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _random_damage_inputs(rng, n, damaged_fraction=0.5):
    """Equivalent strains up to past eps_tu, stretch strains V - I (symmetric) with deformation
    gradients F = V R of rotations up to 0.3 rad, old damage on a fraction of the particles, and
    80% of them allowed to damage."""
    equivalent = rng.uniform(0.0, 0.07, n)
    strain = rng.normal(size=(n, 3, 3)) * 1e-2
    strain = 0.5 * (strain + strain.transpose(0, 2, 1))
    skew = rng.normal(size=(n, 3, 3)) * 0.1
    rotation = np.stack([expm_skew(w - w.T) for w in skew])
    deformation = (np.eye(3) + strain) @ rotation
    old = rng.uniform(0, 1, n) * (rng.uniform(size=n) < damaged_fraction)
    allowed = (rng.uniform(size=n) < 0.8).astype(int)
    return equivalent, strain, deformation, old, allowed


def test_damage_pass_against_float64_reference(device, rng):
    """Non-local strain = Shepard average (eq. 8), D = max(D_old, D(avg)) where allowed, the
    damaged stress of eq. (9) with the Lame terms (nu = 0.25 here) on the stretch strain, rotated:
    P = tau R, Cauchy = P F^T / J (docs/theory.md, 'The objective stress')."""
    from conftest import jittered_lattice
    from reference import pair_geometry

    material = Material(poisson_ratio=0.25)
    x = jittered_lattice(rng, spacing=1.0e-3)
    n = x.shape[0]
    equivalent, strain, deformation, old, allowed = _random_damage_inputs(rng, n, damaged_fraction=0.3)
    (average, new, pk1, cauchy, stress_correction, correction, remaining), spacing, support = launch_damage_pass(
        device, x, equivalent, strain, deformation, old, allowed, material, "1")
    _, _, _, w, _ = pair_geometry(x, support)
    volumes = np.full(n, spacing**3)
    ref_average = (w * volumes * equivalent[None, :]).sum(1) / (w * volumes).sum(1)
    np.testing.assert_allclose(average, ref_average, rtol=2e-5)  # float32 weighted sums
    e = ref_average
    closed = np.clip((1 / e - 1 / EPS_T0) / (1 / EPS_TU - 1 / EPS_T0), 0, 1)
    closed = np.where(e <= EPS_T0, 0.0, np.where(e >= EPS_TU, 1.0, closed))
    ref_d = np.where(allowed == 1, np.maximum(old, closed), old)
    np.testing.assert_allclose(new, ref_d, atol=1e-4)  # float32 average fed to the closed form
    lam, mu = material.lame_lambda, material.shear_modulus
    elastic = lam * np.trace(strain, axis1=1, axis2=2)[:, None, None] * np.eye(3) + 2 * mu * strain
    rotation = np.linalg.solve(np.eye(3) + strain, deformation)
    ref_pk1 = (1 - new)[:, None, None] * elastic @ rotation  # model 1: E(D)/E0 = 1 - D
    np.testing.assert_allclose(remaining, 1 - new, atol=1e-7)  # the momentum pass's scaling, float32
    np.testing.assert_allclose(pk1, ref_pk1, rtol=0, atol=2e-6 * np.abs(elastic).max())  # float32
    ref_cauchy = (1 - new)[:, None, None] * elastic @ (np.eye(3) + strain) / np.linalg.det(deformation)[:, None, None]
    np.testing.assert_allclose(cauchy, ref_cauchy, rtol=0, atol=2e-6 * np.abs(elastic).max())  # float32
    ref_product = np.einsum("iab,ibc->iac", cauchy, correction)
    np.testing.assert_allclose(stress_correction, ref_product, rtol=0, atol=1e-5 * np.abs(ref_product).max())  # float32


def test_damage_is_irreversible_and_grip_particles_never_damage(device, rng):
    from conftest import jittered_lattice

    x = jittered_lattice(rng, spacing=1.0e-3)
    n = x.shape[0]
    zeros = np.zeros((n, 3, 3))
    identity = np.broadcast_to(np.eye(3), (n, 3, 3))
    loaded, *_ = launch_damage_pass(device, x, np.full(n, 0.04), zeros, identity, np.zeros(n), np.ones(n), MATERIAL, "2")
    d_loaded = loaded[1]
    np.testing.assert_allclose(d_loaded, (0.04 - EPS_T0) / (EPS_TU - EPS_T0), atol=1e-5)  # float32 closed form
    # unloading to below the threshold keeps D; the grip (allowed = 0) keeps its D (here 0)
    allowed = (np.arange(n) % 2).astype(int)
    unloaded, *_ = launch_damage_pass(device, x, np.full(n, 0.001), zeros, identity, d_loaded * allowed, allowed,
                                      MATERIAL, "2")
    np.testing.assert_array_equal(unloaded[1], (d_loaded * allowed).astype(np.float32))
    reloaded, *_ = launch_damage_pass(device, x, np.full(n, 0.05), zeros, identity, np.zeros(n), np.zeros(n),
                                      MATERIAL, "2")
    assert np.all(reloaded[1] == 0.0)


def _closed_form(eps, model):
    """D(eps) of eqs. (12a)/(12b) in float64 (docs/theory.md, 'The damage law and its closed forms')."""
    if model == "1":
        d = (1 / eps - 1 / EPS_T0) / (1 / EPS_TU - 1 / EPS_T0)
    else:
        d = (eps - EPS_T0) / (EPS_TU - EPS_T0)
    return np.where(eps <= EPS_T0, 0.0, np.where(eps >= EPS_TU, 1.0, np.clip(d, 0, 1)))


@pytest.mark.parametrize("model", ["1", "2"])
def test_energy_average_of_eq_8c_against_float64_reference(device, rng, model):
    """--nonlocal energy: Y_j of eq. (10) with D_j of the previous step, Y_bar_i its Shepard
    average, eq. (11) at equality with D_i in (1 + beta D)^2 gives eps_bar_i and then D_i. The
    reference forms Y with E0 and alpha + beta as the paper writes it; the kernel's cancelled form
    must agree. Model 2 (beta = eps_tu/eps_t0 - 1 = 1.73) exercises the (1 + beta D) factors."""
    from conftest import jittered_lattice
    from reference import pair_geometry

    x = jittered_lattice(rng, spacing=1.0e-3)
    n = x.shape[0]
    equivalent, strain, deformation, old, allowed = _random_damage_inputs(rng, n)
    (average, new, *_), spacing, support = launch_damage_pass(device, x, equivalent, strain, deformation, old,
                                                              allowed, MATERIAL, model, "energy")
    e0 = MATERIAL.youngs_modulus
    alpha, beta = 1.0, (0.0 if model == "1" else EPS_TU / EPS_T0 - 1.0)
    y = (alpha + beta) * e0 * equivalent**2 / (2.0 * (1.0 + beta * old) ** 2)  # eq. (10) at each j
    _, _, _, w, _ = pair_geometry(x, support)
    weights = w * np.full(n, spacing**3)[None, :]
    y_bar = (weights * y[None, :]).sum(1) / weights.sum(1)
    ref_average = np.sqrt(2.0 * y_bar * (1.0 + beta * old) ** 2 / ((alpha + beta) * e0))
    np.testing.assert_allclose(average, ref_average, rtol=3e-5)  # float32 sums of squares, then a square root
    ref_d = np.where(allowed == 1, np.maximum(old, _closed_form(ref_average, model)), old)
    np.testing.assert_allclose(new, ref_d, atol=2e-4)  # float32 eps_bar through the closed form's slope
    if model == "1":  # beta = 0: the root-mean-square average of the equivalent strain
        rms = np.sqrt((weights * equivalent[None, :] ** 2).sum(1) / weights.sum(1))
        np.testing.assert_allclose(average, rms, rtol=3e-5)  # float32, as above
        linear = (weights * equivalent[None, :]).sum(1) / weights.sum(1)
        assert np.all(average >= linear * (1 - 3e-5))  # RMS >= mean (Jensen), to float32 round-off


def test_local_damage_takes_each_particles_own_strain(device, rng):
    """--nonlocal none: eps_bar_i = eps_i exactly, whatever the neighbours hold."""
    from conftest import jittered_lattice

    x = jittered_lattice(rng, spacing=1.0e-3)
    n = x.shape[0]
    equivalent, strain, deformation, old, allowed = _random_damage_inputs(rng, n)
    (average, new, *_), _, _ = launch_damage_pass(device, x, equivalent, strain, deformation, old, allowed,
                                                  MATERIAL, "1", "none")
    np.testing.assert_array_equal(average, equivalent.astype(np.float32))
    ref_d = np.where(allowed == 1, np.maximum(old, _closed_form(equivalent.astype(np.float32), "1")), old)
    np.testing.assert_allclose(new, ref_d, atol=1e-5)  # float32 closed form


def test_stress_average_of_eq_8b_against_float64_reference(device, rng):
    """--smooth-stress: sigma_i and P_i replaced by sum_j V_j s_j W_ij / S_i, then sigma_i L_i."""
    from conftest import jittered_lattice
    from reference import pair_geometry
    from test_correction import SPACING, SUPPORT, launch_correction
    from warpsph.kernels.damage import smooth_stress
    from warpsph.core.model import kernel_params

    x = jittered_lattice(rng, spacing=SPACING)
    n = x.shape[0]
    search, positions, masses, densities, shepard, correction, _ = launch_correction(device, x)
    pk1 = rng.normal(size=(n, 3, 3)) * 1e8
    cauchy = pk1 + rng.normal(size=(n, 3, 3)) * 1e6
    mats = [wp.array(a.astype(np.float32), dtype=wp.mat33, device=device) for a in (pk1, cauchy)]
    outputs = [wp.zeros(n, dtype=wp.mat33, device=device) for _ in range(3)]
    wp.launch(smooth_stress, dim=n, device=device,
              inputs=[search.neighbours, positions, masses, densities, shepard, *mats, correction,
                      kernel_params(SUPPORT), 0], outputs=outputs)
    smoothed_pk1, smoothed_cauchy, product = (o.numpy().astype(np.float64) for o in outputs)
    _, _, _, w, _ = pair_geometry(x, SUPPORT)
    weights = w * np.full(n, SPACING**3)[None, :]
    weights /= weights.sum(1, keepdims=True)
    scale = np.abs(pk1).max()
    # float32 weighted sums of ~30 terms of O(1e8) Pa
    np.testing.assert_allclose(smoothed_pk1, np.einsum("ij,jab->iab", weights, pk1), rtol=0, atol=2e-6 * scale)
    np.testing.assert_allclose(smoothed_cauchy, np.einsum("ij,jab->iab", weights, cauchy), rtol=0, atol=2e-6 * scale)
    ref_product = np.einsum("iab,ibc->iac", smoothed_cauchy, correction.numpy().astype(np.float64))
    np.testing.assert_allclose(product, ref_product, rtol=0, atol=1e-5 * np.abs(ref_product).max())  # float32
