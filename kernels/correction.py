"""Kernel normalisation and gradient correction (docs/theory.md, 'Shepard normalisation and the corrected gradient').

For each particle i, over the neighbours j inside the support (self included):

- Shepard sum (zeroth-order normalisation): ``S_i = sum_j V_j W_ij``, so that
  ``W~_ij = W_ij / S_i`` reproduces constants exactly, also at the free surface.
- Correction matrix (first order): ``L_i = [sum_j V_j grad W_ij (x) (x_j - x_i)]^-1`` and the
  corrected gradient ``grad^W_ij = L_i grad W_ij``, which makes
  ``sum_j V_j (x_j - x_i) (x) grad^W_ij = I`` and the gradient of any linear field exact.

Both sums are accumulated in the kinematics pass's neighbour loop
(:func:`warpsph.kernels.kinematics.compute_deformation`), which also needs the displacement
gradient; this module holds the inversion and its guard.
"""

import warp as wp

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
