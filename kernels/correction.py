"""Kernel normalisation and gradient correction (BAR.md 3.2-3.3), one neighbour pass.

For each particle i, over the neighbours j inside the support (self included):

- Shepard sum (zeroth-order normalisation): ``S_i = sum_j V_j W_ij``, so that
  ``W~_ij = W_ij / S_i`` reproduces constants exactly, also at the free surface.
The solver computes both inside the kinematics pass (:mod:`~warpsph.kernels.kinematics`), in
the same neighbour loop; this module's kernel computes them alone (for a reference
configuration, and to test them against a NumPy reference).

- Correction matrix (first order): ``L_i = [sum_j V_j grad W_ij (x) (x_j - x_i)]^-1`` and the
  corrected gradient ``grad^W_ij = L_i grad W_ij``, which makes
  ``sum_j V_j (x_j - x_i) (x) grad^W_ij = I`` and the gradient of any linear field exact.
"""

import warp as wp

from warpsph.kernels.spline import KernelParams, cubic_spline, cubic_spline_grad

CORRECTION_MIN_DETERMINANT = wp.constant(1.0e-4)
"""Below this |det| of the moment matrix the neighbourhood is too one-sided to invert and the
particle keeps the uncorrected gradient. On the bar's lattice the determinant is 0.14 inside
and 0.018 at a corner at support/dx = 1.26, near 1 inside at 2.5; the validated minimum
support/dx of 1.2 keeps every particle of the initial lattice above it. It matters once a crack
opens and a particle's neighbours leave its support."""


@wp.func
def invert_moment(moment: wp.mat33):
    """L = moment^-1, or I where the neighbourhood is too one-sided to invert."""
    result = wp.identity(n=3, dtype=wp.float32)
    if wp.abs(wp.determinant(moment)) > CORRECTION_MIN_DETERMINANT:
        result = wp.inverse(moment)
    return result


@wp.kernel
def compute_shepard_and_correction(
    grid: wp.uint64,
    positions: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    kernel: KernelParams,
    # outputs
    shepard_sum: wp.array(dtype=wp.float32),
    correction: wp.array(dtype=wp.mat33),
    neighbour_count: wp.array(dtype=wp.int32),
):
    """Shepard sum S_i [-], correction matrix L_i [-] and neighbour count (self excluded)."""
    i = wp.tid()
    x_i = positions[i]
    total = wp.float32(0.0)
    moment = wp.mat33(0.0)
    count = int(0)

    query = wp.hash_grid_query(grid, x_i, kernel.support_radius)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        x_ij = x_i - positions[j]
        r = wp.length(x_ij)
        if r < kernel.support_radius:
            volume_j = masses[j] / densities[j]
            total += volume_j * cubic_spline(r, kernel)
            # grad W_ij (x) (x_j - x_i), with x_j - x_i = -x_ij
            moment += volume_j * wp.outer(cubic_spline_grad(x_ij, kernel), -x_ij)
            if j != i:
                count += 1

    shepard_sum[i] = total
    neighbour_count[i] = count
    correction[i] = invert_moment(moment)
