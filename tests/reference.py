"""Brute-force float64 NumPy references of the SPH operators (O(n^2), for small particle sets)."""

import numpy as np


def cubic_spline(r, h):
    """Eq. (4), support radius h."""
    q = np.asarray(r, dtype=np.float64) / h
    w = np.where(q < 0.5, 0.5 - 3 * q**2 + 3 * q**3, np.where(q < 1.0, (1 - q) ** 3, 0.0))
    return 16.0 / (np.pi * h**3) * w


def cubic_spline_derivative(r, h):
    q = np.asarray(r, dtype=np.float64) / h
    dw = np.where(q < 0.5, -6 * q + 9 * q**2, np.where(q < 1.0, -3 * (1 - q) ** 2, 0.0))
    return 16.0 / (np.pi * h**3) * dw / h


def pair_geometry(x, h):
    """x_ij = x_i - x_j, r_ij, W_ij, grad_i W_ij for all pairs; entries beyond h are zero."""
    x_ij = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(x_ij, axis=-1)
    inside = r < h
    w = np.where(inside, cubic_spline(r, h), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        dw = np.where(inside & (r > 0), cubic_spline_derivative(r, h) / r, 0.0)
    grad = x_ij * dw[..., None]
    return x_ij, r, inside, w, grad


def shepard_and_correction(x, volumes, h):
    """S_i and L_i = [sum_j V_j gradW_ij (x) (x_j - x_i)]^-1 (docs/theory.md, 'Shepard normalisation and the
    corrected gradient')."""
    x_ij, r, inside, w, grad = pair_geometry(x, h)
    shepard = (w * volumes[None, :]).sum(axis=1)
    moment = np.einsum("j,ija,ijb->iab", volumes, grad, -x_ij)
    return shepard, np.linalg.inv(moment), inside.sum(axis=1) - 1


def corrected_gradient(x, volumes, h, field):
    """(grad f)_i = sum_j V_j (f_j - f_i) (x) L_i gradW_ij for a vector field (n, 3)."""
    _, _, _, _, grad = pair_geometry(x, h)
    _, correction, _ = shepard_and_correction(x, volumes, h)
    corrected = np.einsum("iab,ijb->ija", correction, grad)
    diff = field[None, :, :] - field[:, None, :]
    return np.einsum("j,ija,ijb->iab", volumes, diff, corrected)


def stretch_strain(f):
    """V - I of F = V R in float64 (V = sqrt(F F^T) by the eigen-decomposition), for one F or a stack."""
    values, vectors = np.linalg.eigh(f @ np.swapaxes(f, -1, -2))
    v = np.einsum("...ak,...k,...bk->...ab", vectors, np.sqrt(values), vectors)
    return v - np.eye(3)
