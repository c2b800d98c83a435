"""Cubic spline of the paper's eq. (4) and the constants every neighbour pass shares.

``W(r) = 16/(pi h^3) * {1/2 - 3 q^2 + 3 q^3 for q < 1/2; (1 - q)^3 for 1/2 <= q < 1; 0 beyond}``
with ``q = |x - x'| / h``: here ``h`` is the support radius, as eq. (4) is written.
"""

import warp as wp


@wp.struct
class KernelParams:
    """Constants of the smoothing kernel, built once per run on the host."""

    support_radius: wp.float32
    """Radius h of the spline support, eq. (4) [m]; neighbours lie strictly inside it."""
    normalisation: wp.float32
    """16 / (pi h^3) [1/m^3]."""
    inverse_support_radius: wp.float32
    """1 / h [1/m]: the pair loops multiply by it rather than divide (an IEEE division is some
    ten GPU instructions and a slow-path branch)."""
    derivative_normalisation: wp.float32
    """16 / (pi h^4) [1/m^4], the factor of dW/dr."""


@wp.func
def cubic_spline(r: wp.float32, kernel: KernelParams):
    """W(r) of eq. (4) [1/m^3] for a distance r [m]."""
    q = r / kernel.support_radius
    w = wp.float32(0.0)
    if q < 0.5:
        w = 0.5 - 3.0 * q * q + 3.0 * q * q * q
    elif q < 1.0:
        s = 1.0 - q
        w = s * s * s
    return kernel.normalisation * w


@wp.func
def cubic_spline_derivative(r: wp.float32, kernel: KernelParams):
    """dW/dr of eq. (4) [1/m^4]."""
    q = r / kernel.support_radius
    dw = wp.float32(0.0)
    if q < 0.5:
        dw = -6.0 * q + 9.0 * q * q
    elif q < 1.0:
        s = 1.0 - q
        dw = -3.0 * s * s
    return kernel.normalisation * dw / kernel.support_radius


@wp.func
def cubic_spline_grad(x_ij: wp.vec3, kernel: KernelParams):
    """Gradient of W(x_i - x_j) with respect to x_i [1/m^4], given x_ij = x_i - x_j.

    Zero at r = 0, where the spline is flat, so the self term never contributes to a gradient.
    """
    r = wp.length(x_ij)
    if r <= 0.0:
        return wp.vec3(0.0)
    return x_ij * (cubic_spline_derivative(r, kernel) / r)


@wp.func
def pair_distance(x_ij: wp.vec3):
    """r = |x_ij| [m] of a pair's separation x_ij [m]."""
    return wp.sqrt(wp.dot(x_ij, x_ij))


@wp.func_grad(pair_distance)
def adjoint_pair_distance(x_ij: wp.vec3, adj_r: wp.float32):
    """dr/dx_ij = x_ij / r, and 0 at r = 0: the self pair's separation is identically zero, and
    the square root's own adjoint there (0 times infinity) would make every gradient NaN
    (only differentiable builds compile it, warpsph.calibration.adjoint)."""
    r = wp.sqrt(wp.dot(x_ij, x_ij))
    if r > 0.0:
        wp.adjoint[x_ij] += x_ij * (adj_r / r)


@wp.func
def inverse_distance(r: wp.float32):
    """1 / r [1/m], or 0 at r = 0 (the self pair, where the spline is flat)."""
    return wp.where(r > 0.0, 1.0 / r, 0.0)


@wp.func_grad(inverse_distance)
def adjoint_inverse_distance(r: wp.float32, adj_inverse: wp.float32):
    """-1 / r^2, and 0 at r = 0 (see :func:`adjoint_pair_distance`)."""
    if r > 0.0:
        wp.adjoint[r] -= adj_inverse / (r * r)


@wp.func
def cubic_spline_pair(r: wp.float32, inverse_r: wp.float32, kernel: KernelParams):
    """(W(r) [1/m^3], dW/dr / r [1/m^5]) of eq. (4) for a distance r [m] and its reciprocal
    [1/m], from one q and no division: what a pair loop needs for the value and the gradient
    ``x_ij dW/dr / r``. Give inverse_r = 0 at r = 0, where the spline is flat."""
    q = r * kernel.inverse_support_radius
    w = wp.float32(0.0)
    dw = wp.float32(0.0)
    if q < 0.5:
        w = 0.5 - 3.0 * q * q + 3.0 * q * q * q
        dw = -6.0 * q + 9.0 * q * q
    elif q < 1.0:
        s = 1.0 - q
        w = s * s * s
        dw = -3.0 * s * s
    return wp.vec2(kernel.normalisation * w, kernel.derivative_normalisation * dw * inverse_r)


@wp.kernel
def evaluate_spline(
    distances: wp.array(dtype=wp.float32),
    kernel: KernelParams,
    # outputs
    values: wp.array(dtype=wp.float32),
    derivatives: wp.array(dtype=wp.float32),
    pair_values: wp.array(dtype=wp.vec2),
):
    """W(r) and dW/dr at each distance, and :func:`cubic_spline_pair`'s (W, dW/dr / r): lets
    the host test the device functions directly."""
    tid = wp.tid()
    r = distances[tid]
    values[tid] = cubic_spline(r, kernel)
    derivatives[tid] = cubic_spline_derivative(r, kernel)
    pair_values[tid] = cubic_spline_pair(r, wp.where(r > 0.0, 1.0 / r, 0.0), kernel)
