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


def test_a_generated_specimen_records_its_radii_gap_and_fractions():
    """run.json's derived.grains: the box's default radii and gap, and the fractions the spheres
    and the voxels reach, beside the targets."""
    from warpsph.io.microstructure import default_radius_range, volume_fractions

    params = parse(SpecimenParameters, ["--generate", "grains", "--edge-voxels", "16", "--voxel-size", "1e-6"])
    params.validate()
    problem = SPECIMEN.build(params)
    record = SPECIMEN.describe(params, problem)["grains"]
    assert (record["radius_min"], record["radius_max"]) == default_radius_range(16e-6, 1e-6)
    assert record["radii"] == "default" and record["gap_voxels"] == pytest.approx(np.sqrt(3))
    grains, labels = params.microstructure.generate(1e-6, 16)
    names = {2: "quartz", 3: "calcite", 0: "pore"}
    assert record["voxel_fractions"] == {name: volume_fractions(labels).get(k, 0.0) for k, name in names.items()}
    assert record["count"] == {name: sum(g.label == k for g in grains) for k, name in names.items()}
    for name, target in record["target_fractions"].items():
        # each phase within half a smallest grain (8e-3 of this box); its voxels within the
        # surface layer of its few 2.5-6.25-voxel grains
        assert record["fractions"][name] == pytest.approx(target, abs=0.01), name
        assert record["voxel_fractions"][name] == pytest.approx(target, abs=0.02), name
    assert SPECIMEN.describe(params, SPECIMEN.build(params))["grains"] == record  # reproducible from the seed


@pytest.mark.parametrize("args, fragment", [
    (["--edge-voxels", "24", "--grain-radius-max", "2.5e-5"],
     "--grain-radius-max must be at most half the box edge, 1.2e-05 m (24 voxels of 1e-06 m) (got 2.5e-05)"),
    (["--edge-voxels", "24", "--grain-radius-min", "2e-5"],
     "--grain-radius-min must be at most half the box edge, 1.2e-05 m (24 voxels of 1e-06 m) (got 2e-05)"),
    (["--edge-voxels", "16", "--grain-radius-min", "1e-6", "--grain-radius-max", "2e-6", "--grain-gap", "3e-6"],
     "--quartz-fraction must be reachable by random sequential addition of radii 1e-06 to 2e-06 m with a gap of "
     "3e-06 m in a box of 1.6e-05 m"),
    (["--quartz-fraction", "0.3"], "--calcite-fraction must be at most 0.08, so that the quartz, calcite and pore "
                                   "fractions make at most 0.38 together"),
    (["--seed", "-1"], "--seed must be an integer >= 0 (got -1)"),
])
def test_a_grain_generator_refusal_names_its_flag(args, fragment, tmp_path, capsys):
    """As for tests/bad_input_cases.py: exit code 2, one line naming the flag, the value and what
    is allowed, no traceback, nothing written."""
    from bad_input_cases import prepare
    from warpsph.cli import main

    argv = prepare(tmp_path, ["--generate", "grains", *args], None)
    before = sorted(tmp_path.rglob("*"))
    capsys.readouterr()
    assert main(["scenario", "specimen", *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warpsph: error: ") and "Traceback" not in err[0]
    assert fragment in err[0], err[0]
    assert "radius_range" not in err[0] and "fractions[" not in err[0]  # the generator's own names stay inside
    assert captured.out == "" and sorted(tmp_path.rglob("*")) == before


def test_run_json_records_the_materials_and_numerics_a_grain_run_used():
    """A grain run takes its materials from the phase table, not the --matrix-* flags, and its
    support from --support-voxels, not the smoothing-length default: run.json must say what was
    used (the COx-like table: the clay's eps_t0 4e-4 and eps_tu 2e-3 of warpsph.io.phases.CLAY,
    rigid quartz and calcite) and by which label. The record as the driver starts it (no step)."""
    from warpsph.core.model import Model
    from warpsph.core.runner import Simulation
    from warpsph.io.params import as_record
    from warpsph.io.phases import CLAY
    from warpsph.parallel.driver import start_record

    params = parse(SpecimenParameters, ["--generate", "grains", "--edge-voxels", "16"])
    params.validate()
    problem = SPECIMEN.build(params)
    model = Model.from_problem(problem, "cpu")
    sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit)
    derived = start_record(SPECIMEN, params, problem, model, sim, 0, None)["derived"]
    table = derived["material_table"]
    assert table["clay"] == as_record(CLAY)
    assert {table["quartz"]["kind"], table["calcite"]["kind"]} == {"rigid"}
    assert derived["labels"] == {"1": "clay", "2": "quartz", "3": "calcite"}
    # the support the run uses: --support-voxels' 2.5 voxels, with the default kernel support h
    assert derived["numerics"]["smoothing_length"] == pytest.approx(derived["support_radius"])
    assert derived["support_radius"] == pytest.approx(2.5 * derived["spacing"])
