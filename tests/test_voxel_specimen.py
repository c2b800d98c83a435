"""Voxel specimens from an image or the grain generator (warpsph.core.voxel_specimen through
scenarios/specimen.py): the three image formats give the same particles, the grips are matrix
layers added outside the image, each rigid grain is one body, and a generated microstructure is
the same at every resolution it is voxelised at."""

import numpy as np
import pytest
import tifffile

from warpsph.io.flags import parse
from warpsph.scenarios.specimen import SPECIMEN, SpecimenParameters

SHAPE = (9, 10, 12)  # (z, y, x), no two alike so that a swapped axis shows


def label_image() -> np.ndarray:
    """Clay (1) with a quartz grain (2), a calcite grain (3) touching the image's x faces and a pore (0)."""
    z, y, x = np.meshgrid(*[np.arange(n) + 0.5 for n in SHAPE], indexing="ij")
    labels = np.ones(SHAPE, np.uint16)
    labels[(x - 4) ** 2 + (y - 5) ** 2 + (z - 4.5) ** 2 < 2.6**2] = 2
    labels[(x - 11.5) ** 2 + (y - 2) ** 2 + (z - 2) ** 2 < 2.2**2] = 3
    labels[(x - 8.5) ** 2 + (y - 7.5) ** 2 + (z - 6) ** 2 < 1.6**2] = 0
    return labels


def build(*args):
    params = parse(SpecimenParameters, ["--voxel-size", "1e-6", *args])
    params.validate()
    return params, SPECIMEN.build(params)


def test_tiff_npy_and_raw_of_one_image_give_identical_particles(tmp_path):
    labels = label_image()
    np.save(tmp_path / "image.npy", labels)
    tifffile.imwrite(tmp_path / "image.tif", labels)
    labels.astype(">u2").tofile(tmp_path / "image.raw")
    problems = [build("--image", str(tmp_path / "image.npy"))[1], build("--image", str(tmp_path / "image.tif"))[1],
                build("--image", str(tmp_path / "image.raw"), "--image-shape", *map(str, SHAPE), "--image-dtype",
                      "uint16", "--image-byte-order", "big")[1]]
    first = problems[0]
    for other in problems[1:]:
        assert np.array_equal(first.positions, other.positions)
        assert np.array_equal(first.material_id, other.material_id)
        assert np.array_equal(first.body_id, other.body_id)


def test_the_particles_are_the_solid_voxels_plus_matrix_grips_outside_the_image(tmp_path):
    labels = label_image()
    np.save(tmp_path / "image.npy", labels)
    params, problem = build("--image", str(tmp_path / "image.npy"), "--axis", "x")
    layers = params.grip_layers
    geometry = problem.context
    solid = problem.groups["solid"]
    assert solid.size == int((labels != 0).sum())  # one particle per solid voxel, none for the pore
    # the image's voxel (k, j, i) sits at its centre, the grips outside it along x
    x = problem.positions[solid]
    i = np.round((x[:, 0] + 0.5 * geometry.extent[0]) / 1e-6 - 0.5).astype(int) - layers
    j = np.round((x[:, 1] + 0.5 * geometry.extent[1]) / 1e-6 - 0.5).astype(int)
    k = np.round((x[:, 2] + 0.5 * geometry.extent[2]) / 1e-6 - 0.5).astype(int)
    names = list(problem.materials)
    label_of = {names.index(n): label for label, n in {1: "clay", 2: "quartz", 3: "calcite"}.items()}
    assert np.array_equal(np.vectorize(label_of.get)(problem.material_id[solid]), labels[k, j, i])
    grips = np.concatenate([problem.groups["grip_low"], problem.groups["grip_high"]])
    assert grips.size == 2 * layers * SHAPE[0] * SHAPE[1]
    assert set(problem.material_id[grips]) == {names.index("clay")}  # the matrix, whatever the image's faces hold
    assert geometry.extent[0] == pytest.approx((SHAPE[2] + 2 * layers) * 1e-6)
    # two grains, two bodies; every rigid particle has one, no deformable one
    assert geometry.bodies == 2
    rigid = np.isin(problem.material_id, [names.index("quartz"), names.index("calcite")])
    assert np.array_equal(problem.body_id >= 0, rigid)


def test_generated_grains_are_one_microstructure_at_every_resolution():
    """The same seed, box and gap give the same spheres voxelised afresh: the quartz volume agrees
    between 24 and 36 voxels to the voxelisation's error (a surface layer of half a voxel)."""
    common = ["--generate", "grains", "--edge", "4.8e-5", "--grain-radius-min", "4e-6", "--grain-radius-max",
              "8e-6", "--grain-gap", "3.5e-6", "--seed", "3", "--quartz-fraction", "0.1",
              "--calcite-fraction", "0.1"]
    volumes = []
    for voxel in (2.0e-6, 1.3333333333333333e-6):
        params = parse(SpecimenParameters, common + ["--voxel-size", repr(voxel)])
        params.validate()
        problem = SPECIMEN.build(params)
        quartz = list(problem.materials).index("quartz")
        volumes.append((problem.material_id == quartz).sum() * voxel**3)
        assert problem.context.bodies > 3
    again = SPECIMEN.build(params)
    assert np.array_equal(again.positions, problem.positions)  # reproducible from the seed
    # a few grains of 4-8 um at 1.3-2 um voxels: their voxel volumes differ by a few percent
    assert volumes[1] == pytest.approx(volumes[0], rel=0.08)
