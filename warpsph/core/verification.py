"""The SPH stress and strain of a relaxed specimen against the closed-form sphere solution.

Compared where the comparison means something (docs/theory_specimens.md, 'Finite boxes and how to compare with SPH'): a
particle within a kernel
support of the sphere's surface carries a kernel average of a field that changes over half a
radius, and one within a support of the held outer layers sees the boundary's own stencil, so
both are left out. What remains is compared at each particle's reference position against the
exact field of :mod:`warpsph.core.elasticity`, per unit of the remote stress S.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np


def comparison_masks(reference: np.ndarray, radius: float, support: float, half_edge: float,
                     shell: float) -> dict[str, np.ndarray]:
    """Which particles each measure uses: 'outside' (R >= a + support, and deeper than the held
    shell plus a support from every face) and 'inside' (R <= a - support)."""
    r = np.linalg.norm(reference, axis=1)
    depth = half_edge - np.abs(reference).max(axis=1)
    clear = depth > shell + support
    return {"outside": (r >= radius + support) & clear, "inside": r <= radius - support}


def stress_errors(solution, reference: np.ndarray, stress: np.ndarray, mask: np.ndarray, axis: int) -> dict:
    """Max and RMS of |sigma_aa(SPH) - sigma_aa(exact)| / S over the masked particles, and of
    the whole tensor's Frobenius norm, with the count and the largest exact sigma_aa / S there."""
    s = solution.remote_stress
    exact = solution.stress(reference[mask])
    error = (stress[mask] - exact) / s
    axial = np.abs(error[:, axis, axis])
    tensor = np.linalg.norm(error.reshape(-1, 9), axis=1)
    return {"particles": int(mask.sum()), "axial_max": float(axial.max()), "axial_rms": float(np.sqrt(np.mean(axial**2))),
            "tensor_max": float(tensor.max()), "tensor_rms": float(np.sqrt(np.mean(tensor**2))),
            "exact_axial_max": float(exact[:, axis, axis].max() / s),
            "sph_axial_max": float(stress[mask][:, axis, axis].max() / s)}


def interior_strain_errors(solution, strain: np.ndarray, mask: np.ndarray) -> dict:
    """The inclusion's mean strain against Eshelby's uniform one (relative error of its volumetric
    and deviatoric parts) and the spread of the SPH strain inside (std over |mean|, axial)."""
    exact = solution.interior_strain()
    sph = strain[mask]
    mean = sph.mean(axis=0)

    def parts(e):
        volumetric = np.trace(e)
        return volumetric, e - volumetric / 3.0 * np.eye(3)

    v_sph, d_sph = parts(mean)
    v_exact, d_exact = parts(exact)
    axis = int(np.argmax(np.abs(np.diag(exact))))
    return {"particles": int(mask.sum()),
            "volumetric_error": float((v_sph - v_exact) / v_exact),
            "deviatoric_error": float(np.linalg.norm(d_sph - d_exact) / np.linalg.norm(d_exact)),
            "axial_spread": float(sph[:, axis, axis].std() / abs(mean[axis, axis])),
            "exact_axial": float(exact[axis, axis]), "sph_axial": float(mean[axis, axis])}


def spline_weight(r: np.ndarray, support: float) -> np.ndarray:
    """W(r) of eq. (4) in float64 on the host (kernels/spline.py's cubic_spline) [1/m^3]."""
    q = np.asarray(r, dtype=np.float64) / support
    w = np.where(q < 0.5, 0.5 - 3 * q**2 + 3 * q**3, np.where(q < 1.0, (1 - q) ** 3, 0.0))
    return 16.0 / (np.pi * support**3) * w


def equivalent_strain(strain: np.ndarray) -> np.ndarray:
    """Mazars' tensile equivalent strain sqrt(sum of the positive principal strains squared) [-]
    (kernels/kinematics.py's tensile_equivalent_strain)."""
    principal = np.linalg.eigvalsh(strain)
    return np.sqrt(np.sum(np.clip(principal, 0.0, None) ** 2, axis=-1))


def onset_prediction(solution, reference: np.ndarray, volumes: np.ndarray, particle: int, support: float,
                     youngs_modulus: float, initial_failure_strain: float, damageable: np.ndarray | None = None) -> dict:
    """Where the elastic field says damage starts at ``particle``: its equivalent strain per unit
    of S/E at the particle itself and averaged by the damage kernel's Shepard-normalised spline
    over its support (the strain the non-local rule compares with eps_t0), over the damageable
    particles only as the kernel averages (``damageable``, a mask; None: all), and the remote
    stress E eps_t0 / k_averaged [Pa] at which that average reaches eps_t0."""
    unit = replace(solution, remote_stress=1.0)
    r = np.linalg.norm(reference - reference[particle], axis=1)
    near = r < support
    if damageable is not None:
        near &= damageable
    eq = equivalent_strain(unit.strain(reference[near])) * youngs_modulus
    weight = volumes[near] * spline_weight(r[near], support)
    averaged = float(np.sum(weight * eq) / np.sum(weight))
    return {"point_concentration": float(eq[np.argmin(r[near])]), "averaged_concentration": averaged,
            "predicted_remote_stress": youngs_modulus * initial_failure_strain / averaged}


def pole_peak(solution, reference: np.ndarray, volumes: np.ndarray, stress: np.ndarray, matrix: np.ndarray,
              radius: float, spacing: float, support: float, axis: int) -> dict:
    """The axial stress per unit S at the interface pole, where a rigid sphere concentrates it
    (docs/theory_specimens.md, 'Closed forms: the bonded rigid sphere'): at the matrix particles of the loading axis
    nearest the sphere (both poles,
    within one spacing of the axis), the SPH sigma_aa, the exact one at their centres and the exact
    one averaged over their support by the Shepard-normalised spline over the matrix particles
    (what a kernel-resolved field can carry there), means over the particles found."""
    off_axis = np.linalg.norm(np.delete(reference, axis, axis=1), axis=1)
    r = np.linalg.norm(reference, axis=1)
    candidates = matrix & (off_axis < spacing)
    nearest = r[candidates].min()
    chosen = np.flatnonzero(candidates & (r < nearest + 0.5 * spacing))
    s = solution.remote_stress
    smoothed = []
    for p in chosen:
        d = np.linalg.norm(reference - reference[p], axis=1)
        near = matrix & (d < support)
        weight = volumes[near] * spline_weight(d[near], support)
        smoothed.append(np.sum(weight * solution.stress(reference[near])[:, axis, axis]) / np.sum(weight) / s)
    return {"particles": int(chosen.size), "distance_over_radius": float(nearest / radius),
            "sph": float(stress[chosen, axis, axis].mean() / s),
            "exact_at_particles": float(solution.stress(reference[chosen])[:, axis, axis].mean() / s),
            "exact_smoothed": float(np.mean(smoothed)),
            "exact_at_interface": float(solution.stress(np.eye(3)[axis][None, :] * radius * (1 + 1e-9))[0, axis, axis] / s)}
