"""PCW damage of eqs. (9)-(12): closed forms, bounds, irreversibility, identical stress laws."""

import numpy as np
import pytest
import warp as wp

from warpsph.kernels.damage import evaluate_damage_law
from warpsph.model import damage_params
from warpsph.params import Material

MATERIAL = Material()
EPS_T0, EPS_TU = MATERIAL.initial_failure_strain, MATERIAL.critical_failure_strain


def law(device, model, strain):
    s = wp.array(np.asarray(strain, np.float32), dtype=wp.float32, device=device)
    d = wp.zeros_like(s)
    ratio = wp.zeros_like(s)
    wp.launch(evaluate_damage_law, dim=len(strain), inputs=[s, damage_params(MATERIAL, model)], outputs=[d, ratio],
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
