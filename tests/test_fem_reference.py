"""The finite-element reference of tests/fem_reference.py against exact elasticity, before it is
trusted as the check of the SPH specimens (tools/fem_compare.py): closed forms where trilinear
elements hold the exact field, orderings where there is none, and its own machinery (the fast
assembly against scikit-fem's, the multigrid CG against the direct solve, the rigid tying
against a nearly rigid elastic body, the reading of a warpsph run)."""

import subprocess
import sys

import fem_reference
import numpy as np
import pytest
from fem_reference import (READINGS, VoxelModel, apparent_modulus, assemble, build_mesh, lame, read_warpsph_output,
                           richardson, solve_split)

E, NU, DX = 5.0e9, 0.3, 1.0e-6
ROUND_OFF = 1e-9
"""Relative tolerance of an exact result: the solve's round-off and CG's 1e-10 residual."""


def cut_modulus(model, s, axis=0, planes=None, solver="auto"):
    return solve_split(model, axis, planes, "cut", s, solver)["youngs_modulus"]


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_homogeneous_box_cut_gives_youngs_modulus(axis):
    """Uniaxial stress is a linear displacement field, which trilinear elements hold exactly, so
    the cut reading gives E to round-off at any split, with the planes at voxel centres or faces."""
    shape = [4, 4, 4]
    shape[axis] = 6
    model = VoxelModel.of(np.full(shape, E), NU, DX)
    for s, planes in ((2, None), (4, None), (1, (0.0, 6.0))):
        assert cut_modulus(model, s, axis, planes) == pytest.approx(E, rel=ROUND_OFF)


def test_layers_in_series_give_the_series_modulus():
    """Layers normal to the axis with nu = 0: uniform stress, a displacement linear in each layer
    with its kink at a node, exact in trilinear elements: 1 / (f1 / E1 + f2 / E2) to round-off."""
    youngs = np.full((6, 3, 3), E)
    youngs[3:] = 3 * E  # the gauge, 0.5 to 5.5 voxels, is half of each
    model = VoxelModel.of(youngs, 0.0, DX)
    exact = 1.0 / (0.5 / E + 0.5 / (3 * E))
    for s in (2, 4):
        assert cut_modulus(model, s) == pytest.approx(exact, rel=ROUND_OFF)


def test_laminate_along_the_axis_gives_the_voigt_average():
    """Layers parallel to the axis with one nu: the same uniaxial strain and contraction in each,
    compatible at the interface, exact: f1 E1 + f2 E2 to round-off."""
    youngs = np.full((6, 4, 3), E)
    youngs[:, 1:] = 4 * E  # a quarter of the section at E, three quarters at 4 E
    model = VoxelModel.of(youngs, NU, DX)
    assert cut_modulus(model, 2) == pytest.approx(0.25 * E + 0.75 * 4 * E, rel=ROUND_OFF)


def test_a_pore_softens_and_stiff_or_rigid_inclusions_stiffen():
    """No closed form for a voxel in a finite box: the orderings pore < matrix < 10 E inclusion <
    rigid inclusion hold by the energy theorems, each by more than round-off (at least 0.1%)."""
    centre = (slice(2, 3),) * 3
    youngs = np.full((5, 5, 5), E)
    pore, stiff = youngs.copy(), youngs.copy()
    pore[centre], stiff[centre] = 0.0, 10 * E
    body = np.full((5, 5, 5), -1)
    body[centre] = 0
    values = [cut_modulus(VoxelModel.of(y, NU, DX, b), 2) for y, b in ((pore, None), (youngs, None), (stiff, None),
                                                                       (youngs, body))]
    assert values[1] == pytest.approx(E, rel=ROUND_OFF)
    assert all(b > a * 1.001 for a, b in zip(values, values[1:]))


def test_rigid_tying_matches_a_nearly_rigid_body():
    """A face-connected staircase of rigid voxels, which turns under the load, against the same
    voxels elastic at 1e6 E: the stiff body's own compliance is about 1e-6 of the matrix's, so
    they agree to 1e-5 (a tied motion that is not rigid, a sign off in theta x r, errs by 1.6%)."""
    youngs, body = np.full((6, 5, 5), E), np.full((6, 5, 5), -1)
    for voxel in ((1, 1, 2), (2, 1, 2), (2, 2, 2), (3, 2, 2), (3, 3, 2)):
        body[voxel] = 0
    stiff = np.where(body == 0, 1e6 * E, youngs)
    rigid, elastic = (solve_split(VoxelModel.of(y, NU, DX, b), 0, None, "cut", 2, "direct")["youngs_modulus"]
                      for y, b in ((youngs, body), (stiff, None)))
    assert rigid == pytest.approx(elastic, rel=1e-5)
    assert rigid > 1.1 * E  # and the body does stiffen the box


def test_grip_material_outside_the_planes_restrains_the_contraction():
    """A homogeneous box: cut is exact (E); attached grip material stops the planes contracting
    freely, and grip material driven axially as well stops more: kept > attached > cut, each by
    more than 0.1%."""
    model = VoxelModel.of(np.full((6, 4, 4), E), NU, DX, grip_layers=2)
    cut, attached, kept = (solve_split(model, 0, None, r, 2)["youngs_modulus"] for r in ("cut", "attached", "kept"))
    assert cut == pytest.approx(E, rel=ROUND_OFF)
    assert attached > 1.001 * cut and kept > 1.001 * attached


def test_fast_assembly_equals_scikit_fem():
    """The chunked assembly of per-element Lame constants against scikit-fem's asm, one material at
    a time: the same matrix to round-off (1e-12 of its largest entry)."""
    from skfem import Basis, ElementHex1, ElementVector, asm
    from skfem.models.elasticity import linear_elasticity

    youngs = np.full((3, 2, 2), E)
    youngs[1] = 3 * E
    model = VoxelModel.of(youngs, NU, DX)
    mesh = build_mesh(model, 0, (1, 5), "kept", 2)[0]
    fast = assemble(model, mesh, 2, chunk=5).toarray()
    element_youngs = youngs[np.floor(mesh.p[0, mesh.t].mean(axis=0) / DX).astype(int), 0, 0]
    reference = sum(asm(linear_elasticity(*lame(value, NU)),
                        Basis(mesh, ElementVector(ElementHex1()), elements=np.flatnonzero(element_youngs == value)))
                    for value in (E, 3 * E)).toarray()
    assert np.abs(fast - reference).max() <= 1e-12 * np.abs(reference).max()


@pytest.mark.parametrize("reading", READINGS)
def test_multigrid_cg_matches_the_direct_solve(reading, monkeypatch):
    """A pore and a rigid body, on three grids (the coarsest made small for it): the multigrid CG
    (residual 1e-10) and SuperLU agree to 1e-8, and the grips' forces balance to 1e-8."""
    youngs, body = np.full((6, 4, 4), E), np.full((6, 4, 4), -1)
    youngs[2, 1, 1] = 0.0
    body[3:5, 2, 1:3] = 0
    model = VoxelModel.of(youngs, NU, DX, body, grip_layers=1)
    monkeypatch.setattr(fem_reference, "COARSEST", 100)
    direct, iterative = (solve_split(model, 0, None, reading, 2, solver) for solver in ("direct", "cg"))
    assert iterative["iterations"] > 3 and abs(iterative["force_balance"]) < 1e-8
    assert iterative["youngs_modulus"] == pytest.approx(direct["youngs_modulus"], rel=1e-8)


def test_richardson_recovers_the_limit_of_its_order():
    """Values a + c h^p are extrapolated to a exactly for p = 1 and 2, and p is observed."""
    splits = (2, 4, 8)
    for p in (1, 2):
        out = richardson(splits, [3.0 + 0.5 / s**p for s in splits])
        assert out[f"order_{p}"] == pytest.approx(3.0, rel=1e-12)
        assert out["observed_order"] == pytest.approx(p, rel=1e-9)
    assert apparent_modulus(VoxelModel.of(np.full((4, 3, 3), E), NU, DX), splits=(2, 4))["order_2"] == \
        pytest.approx(E, rel=ROUND_OFF)


def test_reads_the_voxels_of_a_warpsph_specimen(tmp_path):
    """An image with a pore and a rigid grain off every symmetry plane, run by warpsph for a few
    steps: each voxel read back at its place (the image's (z, y, x) as (x, y, z), with the added
    grip layers along x), the grain rigid (body 0), the clay's constants, the planes at the gauge."""
    labels = np.ones((6, 7, 8), np.uint8)
    labels[1, 2, 5] = 0
    labels[3:5, 4:6, 1:3] = 2  # quartz: rigid in the default phase table
    np.save(tmp_path / "image.npy", labels)
    flags = ["--image", str(tmp_path / "image.npy"), "--voxel-size", "1e-6", "--ramp-transits", "0",
             "--strain-rate", "1e6", "--frames", "1", "--device", "cpu", "--quiet", "--out", str(tmp_path / "run")]
    run = subprocess.run([sys.executable, "-m", "warpsph", "scenario", "specimen", *flags],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    model, axis = read_warpsph_output(tmp_path / "run")
    grips = model.grip_layers
    expected = np.pad(labels.transpose(2, 1, 0), ((grips, grips), (0, 0), (0, 0)), constant_values=1)
    assert axis == 0 and grips == 3 and model.dx == pytest.approx(DX) and model.youngs.shape == expected.shape
    assert np.array_equal(model.body, np.where(expected == 2, 0, -1))
    assert np.array_equal(model.youngs, np.select([expected == 1, expected == 2], [E, np.inf], 0.0))
    assert np.all(model.poisson[expected == 1] == NU) and model.grip_planes(axis) == (2.5, 11.5)
