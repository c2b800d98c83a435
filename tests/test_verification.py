"""3D verification against closed-form elasticity (docs/theory_specimens.md), short forms for the CPU:
a pore and an elastic inclusion of 4 spacings in a box of half-width 2.5 radii, loaded by the
exact displacement of the infinite-body solution on its outer layers (which removes the box's
finite-size error), brought to rest by dynamic relaxation, compared particle by particle with
the exact field (warpsph.core.verification) where a kernel support does not straddle the sphere's
surface or the held layers. The resolved forms are `warpsph study cavity` and `... inclusion`."""

from __future__ import annotations

import json

import pytest

from warpsph.cli import main

BOX = ["--edge-voxels", "20", "--radius-voxels", "4", "--boundary", "exact", "--relax", "--frames", "1",
       "--device", "cpu", "--quiet"]


def run(tmp_path, name, *args) -> dict:
    out = tmp_path / name
    assert main(["scenario", "specimen", *BOX, *args, "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["relaxation"]["converged"]  # at rest: kinetic below 1e-6 of elastic energy
    return record


@pytest.mark.parametrize("nu", [0.2, 0.3])
def test_stress_around_a_spherical_pore(tmp_path, nu):
    """Southwell-Gough: sigma_xx on the equatorial plane falls from K_t S at the surface to S;
    measured (nu = 0.3; 0.2 within 0.1% of it) 1.5% of S at most, 1.0% RMS on the equator from
    r = a + support out, and 3.1% RMS over every component elsewhere outside (a = 4 spacings,
    volume-equivalent radius; 4.2%, 1.0% and 1.5% at a = 8, docs/validation_spheres.md)."""
    v = run(tmp_path, f"pore{nu}", "--generate", "cavity", "--matrix-poisson-ratio", str(nu))["verification"]
    # a 4-spacing pore, the field compared from a + 1.9 dx: a few percent of S
    assert v["equator"]["axial_max"] < 0.05
    assert v["outside"]["tensor_rms"] < 0.06
    # the equator's peak is the concentration, not the far field: it must be seen
    assert v["equator"]["exact_axial_max"] > 1.15 and abs(v["equator"]["sph_axial_max"] - v["equator"]["exact_axial_max"]) < 0.05


@pytest.mark.parametrize("contrast", [3.0, 1.0 / 3.0])
def test_uniform_strain_inside_an_elastic_inclusion(tmp_path, contrast):
    """Eshelby: the strain inside is uniform, its volumetric part scaled by (3K + 4mu)/(3K_i + 4mu)
    and its deviatoric part by 1/(1 + beta(mu_i/mu - 1)); nu = 0.25 on both sides. Measured at
    a = 4: volumetric 1.0% and 1.8%, deviatoric 1.0% and 2.1% off, spread 0.7% and 0.9% (3x
    stiffer, 3x softer)."""
    e = 5.0e9 * contrast
    record = run(tmp_path, f"inclusion{contrast:.2f}", "--generate", "inclusion", "--matrix-poisson-ratio", "0.25",
                 "--inclusion-youngs-modulus", repr(e), "--inclusion-poisson-ratio", "0.25",
                 "--inclusion-density", "2350")
    inside = record["verification"]["inclusion"]
    assert inside["particles"] >= 20  # R <= a - support still holds some particles at a = 4
    # the 5% (at a >= 8 spacings) already holds at 4
    assert abs(inside["volumetric_error"]) < 0.05 and inside["deviatoric_error"] < 0.05
    assert inside["axial_spread"] < 0.05  # uniform: the spread over the interior is small
    assert record["verification"]["equator"]["axial_max"] < 0.05


def test_damage_starts_on_the_pore_equator_at_the_kernel_averaged_concentration(tmp_path):
    """A damageable clay matrix (eps_t0 = 3e-4) round a pore of 4 spacings, the exact far field
    raised slowly (10 transits) to 1.2 MPa: the first damaged particles sit on the equator, next to
    the surface; damage then grows in the plane normal to the load; and the remote stress at the
    first damage is where the elastic field's equivalent strain, averaged by the damage kernel over
    the support, reaches eps_t0. Measured: 1.031 MPa against 0.969 MPa from that average (+6.4%),
    and against E eps_t0 / 2.005 = 0.748 MPa from the exact surface concentration."""
    record = run(tmp_path, "onset", "--generate", "cavity", "--remote-stress", "1.2e6", "--ramp-transits", "10",
                 "--hold-transits", "5")
    first, support, a = record["first_damage"], record["derived"]["support_radius"], record["derived"]["equivalent_radius"]
    assert all(d < 1.0 for d in first["off_plane_over_support"])  # on the equator, within one support
    assert all(r < 1.0 + support / a for r in first["distance_over_radius"])  # next to the surface
    spread = first["final_spread"]
    assert spread["particles"] > 2 * len(first["particles"])  # it grew
    assert spread["rms_along_axis"] < 0.3 * spread["rms_across_axis"]  # as a disc normal to the load
    onset = record["verification"]["onset"]
    # the SPH strain near the surface and the slow ramp's residual lag; the surface value
    # (a 38% gap) would fail this
    assert onset["measured_remote_stress"] == pytest.approx(onset["predicted_remote_stress"], rel=0.1)
    assert onset["averaged_concentration"] < onset["point_concentration"] < 2.005  # averaging lowers the peak


RIGID = ["--generate", "inclusion", "--inclusion-kind", "rigid", "--inclusion-density", "2650"]


def test_stress_concentration_at_the_pole_of_a_rigid_sphere(tmp_path):
    """A bonded rigid sphere (one rigid body) in the clay, nu = 0.3: sigma_xx at the matrix
    particles next to the poles against the exact field (docs/theory_specimens.md, 'Closed forms: the bonded rigid
    sphere'; 1.938 S at the interface,
    1.988 S at those particles, 1.913 S kernel-averaged over their support). Measured at a = 4:
    1.93 S, 1.0% over the averaged value; 1.97 S against 2.00 S (1.5% under) at a = 8
    (docs/validation.md)."""
    v = run(tmp_path, "rigid", *RIGID)["verification"]
    peak = v["pole_peak"]
    assert peak["exact_at_interface"] == pytest.approx(126.0 / 65.0, rel=1e-6)  # 9(1 - nu)/((1 + nu)(4 - 5 nu))
    # the 5% a first matrix layer must meet; at a = 4 the voxels' staircase has steps of a quarter
    # radius (a pole field off by 9.5% when the interface stood at the rigid particles' centres)
    assert peak["sph"] == pytest.approx(peak["exact_smoothed"], rel=0.05)
    assert peak["sph"] > 1.5  # the concentration is carried, not lost to a free-surface-like interface
    assert v["outside"]["tensor_rms"] < 0.1


def test_damage_starts_at_the_pole_of_a_rigid_sphere(tmp_path):
    """The clay round a rigid sphere of 4 spacings, the exact far field raised slowly to 1.4 MPa:
    the first damaged particles sit on the loading axis next to the interface (the rigid sphere's
    tensile spot, docs/theory_specimens.md, 'Where damage starts: onset loads from the stress concentration'), at the
    remote stress where the elastic equivalent strain,
    averaged by the damage kernel over the matrix particles of the support, reaches eps_t0.
    Measured 0.863 MPa against 0.868 MPa (-0.5%: the SPH field at the pole is within 1% of the
    smoothed exact one at this resolution, the test above); the exact interface concentration
    k_w = 1.671 would say 0.898 MPa."""
    out = tmp_path / "onset"
    assert main(["scenario", "specimen", *BOX[:6], "--frames", "1", "--device", "cpu", "--quiet", *RIGID,
                 "--remote-stress", "1.4e6", "--ramp-transits", "10", "--hold-transits", "5", "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    first, support, a = record["first_damage"], record["derived"]["support_radius"], record["derived"]["equivalent_radius"]
    assert all(d < 1.0 for d in first["off_axis_over_support"])  # on the axis, within one support
    assert all(r < 1.0 + support / a for r in first["distance_over_radius"])  # next to the interface
    onset = record["verification"]["onset"]
    # the pole field's error at a 4-voxel sphere (the test above) and the ramp's lag, as for the pore
    assert onset["measured_remote_stress"] == pytest.approx(onset["predicted_remote_stress"], rel=0.1)
