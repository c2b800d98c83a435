"""The grips' mirror image (kernels/mirror_grips.py, warpsph.core.boundary.MirrorImage;
docs/theory_specimens.md, 'The grips: a cut held along the axis'): the kernels against a float64
reflection, the partners found on the lattice, and a homogeneous box, whose exact answer is a
uniform uniaxial stress, pulled by the mirrored grips."""

import json

import meshio
import numpy as np
import pytest
import warp as wp

from warpsph.core.boundary import BoundaryError, MirrorImage, grip_groups, mirror_arrays
from warpsph.kernels import mirror_grips


def lattice(n: int, dx: float = 1.0e-6) -> np.ndarray:
    """An n^3 lattice of voxel centres [m], x varying slowest."""
    c = (np.arange(n) + 0.5) * dx
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), axis=-1).reshape(-1, 3)


def reflect(axis: int) -> np.ndarray:
    m = np.eye(3)
    m[axis, axis] = -1.0
    return m


@pytest.mark.parametrize("axis", [0, 2])
def test_partners_and_feet_are_the_reflections_in_the_plane(axis):
    x = lattice(6)
    layer = np.rint(x[:, axis] / 1.0e-6 - 0.5).astype(int)
    groups = grip_groups(layer, 6, 3)
    arrays = mirror_arrays(MirrorImage("grip_high_ghosts", "grip_high_plane", "xyz"[axis]), groups, x)
    assert len(arrays) == 2 * 36  # two layers of 6 x 6 beyond the plane at layer 3
    plane = x[groups["grip_high_plane"][0], axis]
    g, p, m = x[arrays.ghost], x[arrays.foot], x[arrays.partner]
    np.testing.assert_allclose(m[:, axis], 2.0 * plane - g[:, axis], rtol=0, atol=1e-15)
    np.testing.assert_allclose(p[:, axis], plane, rtol=0, atol=1e-15)
    lateral = [a for a in range(3) if a != axis]
    np.testing.assert_array_equal(m[:, lateral], g[:, lateral])
    np.testing.assert_array_equal(p[:, lateral], g[:, lateral])


def test_a_ghost_without_a_partner_or_a_rank_without_it_is_refused():
    x = lattice(6)
    layer = np.rint(x[:, 0] / 1.0e-6 - 0.5).astype(int)
    groups = grip_groups(layer, 6, 3)
    condition = MirrorImage("grip_low_ghosts", "grip_low_plane", "x")
    hole = groups["grip_low_plane"][0] + 2 * 36  # the particle two layers inside the plane: a partner
    keep = np.ones(len(x), bool)
    keep[hole] = False
    index = np.cumsum(keep) - 1
    cut = {k: index[v[keep[v]]] for k, v in groups.items()}
    with pytest.raises(BoundaryError, match="partner at its reflection"):
        mirror_arrays(condition, cut, x[keep])
    owned = np.ones(len(x), bool)
    owned[hole] = False  # held by another rank
    with pytest.raises(BoundaryError, match="rank's block"):
        mirror_arrays(condition, groups, x, owned)
    assert len(mirror_arrays(condition, groups, x, np.zeros(len(x), bool))) == 0  # a rank with none of them


@pytest.mark.parametrize("axis", [0, 1])
def test_the_kernels_reflect_motion_and_fields_as_a_float64_reference(device, rng, axis):
    x = lattice(6)
    layer = np.rint(x[:, axis] / 1.0e-6 - 0.5).astype(int)
    groups = grip_groups(layer, 6, 3)
    arrays = mirror_arrays(MirrorImage("grip_low_ghosts", "grip_low_plane", "xyz"[axis]), groups, x)
    n, m = len(x), reflect(axis)
    vectors = {k: rng.normal(size=(n, 3)) for k in ("u", "v")}
    tensors = {k: rng.normal(size=(n, 3, 3)) for k in ("correction", "F", "strain", "P", "sigma", "sigmaL")}
    scalars = {k: rng.uniform(0.5, 2.0, n) for k in ("rho", "shepard", "eps", "E", "volume", "share")}

    def dev(values, dtype):
        return wp.array(np.asarray(values, np.float32), dtype=dtype, device=device)

    index = [wp.array(getattr(arrays, f), dtype=wp.int32, device=device) for f in ("ghost", "foot", "partner", "axis")]
    ghost, foot, partner, axes = index
    motion = [dev(x + vectors["u"], wp.vec3), dev(vectors["u"], wp.vec3), dev(vectors["v"], wp.vec3)]
    wp.launch(mirror_grips.mirror_motion, dim=len(arrays), device=device,
              inputs=[ghost, foot, partner, axes, dev(x, wp.vec3)], outputs=motion)
    kin = [dev(scalars["rho"], wp.float32), dev(scalars["shepard"], wp.float32), dev(scalars["eps"], wp.float32),
           dev(tensors["correction"], wp.mat33), dev(tensors["F"], wp.mat33), dev(tensors["strain"], wp.mat33)]
    wp.launch(mirror_grips.mirror_kinematics, dim=len(arrays), device=device, inputs=[ghost, partner, axes],
              outputs=kin)
    stress = [dev(scalars["E"], wp.float32), dev(tensors["P"], wp.mat33), dev(tensors["sigma"], wp.mat33),
              dev(tensors["sigmaL"], wp.mat33)]
    wp.launch(mirror_grips.mirror_stresses, dim=len(arrays), device=device, inputs=[ghost, partner, axes],
              outputs=stress)

    g, p, q = arrays.ghost, arrays.foot, arrays.partner
    e = np.eye(3)[axis]
    tol = dict(rtol=1e-6, atol=1e-6)  # float32 of O(1) values
    for out, key in zip(motion[1:], ("u", "v")):
        a = vectors[key]
        expected = a[q] @ m.T + 2.0 * (a[p] @ e)[:, None] * e
        np.testing.assert_allclose(out.numpy()[g], expected, **tol)
    np.testing.assert_allclose(motion[0].numpy()[g], x[g] + motion[1].numpy()[g], **tol)
    for out, key in zip(kin[3:] + stress[1:], ("correction", "F", "strain", "P", "sigma", "sigmaL")):
        np.testing.assert_allclose(out.numpy()[g], m @ tensors[key][q] @ m, **tol)
    for out, key in zip(kin[:3] + stress[:1], ("rho", "shepard", "eps", "E")):
        np.testing.assert_allclose(out.numpy()[g], scalars[key][q], **tol)
    free = np.setdiff1d(np.arange(n), g)  # every other slot untouched
    np.testing.assert_array_equal(motion[1].numpy()[free], np.float32(vectors["u"][free]))
    np.testing.assert_array_equal(stress[2].numpy()[free], np.float32(tensors["sigma"][free]))


def test_a_homogeneous_box_between_mirrored_grips_carries_e_and_a_uniform_stress(tmp_path):
    """The exact answer is uniaxial stress S = E eps everywhere: E_app = E, and the slab-mean axial
    stress F/A in every slab of voxels between the planes. The mirror continues the uniform
    field linearly, so the grips add no error; the grips whose outer layers moved with the plane
    gave E_app 2% under E at 16^3 and slab means from 0.934 to 1.138 F/A."""
    from warpsph.cli import main

    out = tmp_path / "box"
    youngs = 5.0e9
    assert main(["scenario", "specimen", "--generate", "box", "--edge-voxels", "12", "--matrix-youngs-modulus",
                 repr(youngs), "--matrix-damage-model", "none", "--frames", "1", "--device", "cpu", "--quiet",
                 "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    table = np.genfromtxt(out / "response.csv", delimiter=",", names=True)
    after = table[table["t"] > record["derived"]["ramp_time"]]
    slope = np.polyfit(after["applied_strain"], after["axial_stress"], 1)[0]
    # left: the lateral free surfaces' SPH error, first order in dx / L (a grip end effect of the
    # old kind is 2% at this size)
    assert slope == pytest.approx(youngs, rel=5e-3)

    mesh = meshio.read(out / record["frames"][-1]["file"])
    x = mesh.point_data["reference_position"][:, 0]
    sigma = mesh.point_data["cauchy_stress"].reshape(-1, 3, 3)[:, 0, 0]
    dx = record["derived"]["spacing"]
    layer = np.rint((x - x.min()) / dx).astype(int)
    grips = record["derived"]["grip_layers"]
    means = np.array([sigma[layer == k].mean() for k in range(grips, 12 - grips)])
    # 2%: the bound asked of the slabs between the planes; the dynamic loading's own share is under
    # 0.1% (kinetic over elastic energy ~1e-4 at its end)
    np.testing.assert_allclose(means / table["axial_stress"][-1], 1.0, rtol=0, atol=0.02)
