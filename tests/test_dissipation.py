"""The damage dissipation, the integral of V0 Y dD (kernels/damage.py: accumulate_dissipation),
along a monotonic strain history to complete failure: it must sum to the area under the bilinear
stress-strain law, E0 eps_t0 eps_tu / 2 per unit volume, for both damage models (their Y and D
differ, their stress-strain law does not), and match the float64 rectangle rule step by step."""

import numpy as np
import pytest
import warp as wp

from warpsph.kernels.damage import MaterialParams, accumulate_dissipation
from warpsph.core.model import material_params
from warpsph.io.params import Material

E0, EPS_T0, EPS_TU, VOLUME = 5.0e9, 4.0e-4, 2.0e-3, 1.0e-18


def damage_of(eps: np.ndarray, model: str) -> np.ndarray:
    """D(eps) of docs/theory.md, 'The damage law and its closed forms' in float64."""
    if model == "1":
        d = (1.0 / eps - 1.0 / EPS_T0) / (1.0 / EPS_TU - 1.0 / EPS_T0)
    else:
        d = (eps - EPS_T0) / (EPS_TU - EPS_T0)
    return np.clip(np.where(eps <= EPS_T0, 0.0, d), 0.0, 1.0)


@pytest.mark.parametrize("model", ["1", "2"])
def test_dissipation_to_failure_is_the_area_under_the_bilinear_law(device, model):
    material = Material(youngs_modulus=E0, poisson_ratio=0.3, density=2350.0, damage_model=model,
                        initial_failure_strain=EPS_T0, critical_failure_strain=EPS_TU)
    steps = 4000
    eps = np.linspace(EPS_T0, EPS_TU, steps + 1).astype(np.float32)  # one particle's history, a step per row
    d = damage_of(eps.astype(np.float64), model).astype(np.float32)
    arrays = {name: wp.array(values, dtype=wp.float32, device=device) for name, values in
              (("eps", eps[1:]), ("old", d[:-1]), ("new", d[1:]))}
    materials = wp.array([material_params(material)], dtype=MaterialParams, device=device)
    total = wp.zeros(steps, dtype=wp.float64, device=device)
    out = wp.zeros(steps, dtype=wp.float64, device=device)
    # each row its own particle: the increments of the history, each from zero
    wp.launch(accumulate_dissipation, dim=steps, device=device,
              inputs=[arrays["eps"], arrays["old"], arrays["new"], wp.zeros(steps, dtype=wp.int32, device=device),
                      materials, wp.full(steps, VOLUME, dtype=wp.float64, device=device), total], outputs=[out])
    increments = out.numpy()
    e, dn, do = eps[1:].astype(np.float64), d[1:].astype(np.float64), d[:-1].astype(np.float64)
    beta = 0.0 if model == "1" else EPS_TU / EPS_T0 - 1.0
    expected = VOLUME * (1 + beta) * E0 * e**2 / (2 * (1 + beta * dn) ** 2) * (dn - do)
    # float32 inputs, float64 products: the release Y is formed in float32 (7 digits)
    assert np.allclose(increments, expected, rtol=1e-6, atol=0)
    area = 0.5 * E0 * EPS_T0 * EPS_TU * VOLUME
    # the right-rectangle rule over 4000 increments: its error is about Y's change per step, 1e-3
    assert increments.sum() == pytest.approx(area, rel=2e-3)
