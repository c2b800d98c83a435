"""Cubic spline of eq. (4): normalisation, moments, compact support, derivative."""

import math

import numpy as np
import pytest
import warp as wp

from reference import cubic_spline, cubic_spline_derivative
from warpsph.kernels.spline import evaluate_spline
from warpsph.core.model import kernel_params

H = 2.5e-3


def evaluate(device, r, pair=False):
    """(W, dW/dr) by cubic_spline and cubic_spline_derivative, or with pair=True
    (W, dW/dr / r) by cubic_spline_pair, the pair loops' form."""
    r_dev = wp.array(np.asarray(r, np.float32), dtype=wp.float32, device=device)
    values = wp.zeros_like(r_dev)
    derivatives = wp.zeros_like(r_dev)
    pair_values = wp.zeros(len(r), dtype=wp.vec2, device=device)
    wp.launch(evaluate_spline, dim=len(r), inputs=[r_dev, kernel_params(H)],
              outputs=[values, derivatives, pair_values], device=device)
    if pair:
        return pair_values.numpy()[:, 0].astype(np.float64), pair_values.numpy()[:, 1].astype(np.float64)
    return values.numpy().astype(np.float64), derivatives.numpy().astype(np.float64)


def test_device_spline_matches_float64_reference(device):
    r = np.linspace(0.0, 1.2 * H, 241)
    w, dw = evaluate(device, r)
    scale = 16.0 / (math.pi * H**3)
    np.testing.assert_allclose(w, cubic_spline(r, H), rtol=0, atol=2e-6 * scale)  # float32 round-off of O(1) terms
    np.testing.assert_allclose(dw, cubic_spline_derivative(r, H), rtol=0, atol=2e-6 * scale / H)  # same, for dW/dr


def test_pair_form_matches_float64_reference(device):
    """cubic_spline_pair, which multiplies by 1/h and 1/r instead of dividing, gives W and
    dW/dr / r, and 0 for the slope at r = 0 (the self pair)."""
    r = np.linspace(0.0, 1.2 * H, 241)
    w, slope = evaluate(device, r, pair=True)
    scale = 16.0 / (math.pi * H**3)
    np.testing.assert_allclose(w, cubic_spline(r, H), rtol=0, atol=2e-6 * scale)  # float32 round-off of O(1) terms
    inside = r > 0
    expected = cubic_spline_derivative(r[inside], H) / r[inside]
    # float32 round-off of dW/dr relative to its scale, divided by r (largest near r = 0, where dW/dr -> 0)
    np.testing.assert_allclose(slope[inside] * r[inside], expected * r[inside], rtol=0, atol=2e-6 * scale / H)
    assert slope[0] == 0.0


def test_spline_is_zero_on_and_beyond_the_support(device):
    for pair in (False, True):
        w, dw = evaluate(device, [H, 1.0001 * H, 2 * H, 10 * H], pair)
        assert np.all(w == 0.0) and np.all(dw == 0.0)


def test_device_spline_integrates_to_one_with_the_known_second_moment(device):
    """int W dV = 1 and int r^2 W dV = 9 h^2 / 40 (eq. 4 integrated in closed form), evaluated by
    the device function on a fine 3D lattice of cell centres (midpoint rule)."""
    n = 64
    s = (np.arange(n) + 0.5) / n * 2 * H - H
    x, y, z = np.meshgrid(s, s, s, indexing="ij")
    r = np.sqrt(x**2 + y**2 + z**2).ravel()
    w, _ = evaluate(device, r)
    cell = (2 * H / n) ** 3
    assert (w * cell).sum() == pytest.approx(1.0, rel=3e-3)  # midpoint rule at h/dx = 32
    assert (w * r**2 * cell).sum() == pytest.approx(9.0 / 40.0 * H**2, rel=3e-3)  # same quadrature error


def test_derivative_equals_finite_difference(device):
    r = np.linspace(0.02 * H, 0.98 * H, 97)
    step = 1e-4 * H
    w_plus, _ = evaluate(device, r + step)
    w_minus, _ = evaluate(device, r - step)
    _, dw = evaluate(device, r)
    # centred difference in float64 of the reference, and the device's derivative against it
    fd = (cubic_spline(r + step, H) - cubic_spline(r - step, H)) / (2 * step)
    scale = 16.0 / (math.pi * H**4)
    np.testing.assert_allclose(dw, fd, rtol=0, atol=1e-4 * scale)  # O(step^2) error and float32 round-off
    # the device values themselves differentiate to the device derivative (float32 noise / step)
    np.testing.assert_allclose((w_plus - w_minus) / (2 * step), dw, rtol=0, atol=2e-2 * scale)
