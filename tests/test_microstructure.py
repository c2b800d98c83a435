"""warpsph.io.phases and warpsph.io.microstructure: the phase file and its refusals, random grains (seeded,
apart, at their fractions), voxelisation against a per-voxel test, connected bodies against a
breadth-first search."""

from collections import deque
from pathlib import Path

import numpy as np
import pytest

from warpsph.io.microstructure import (COX_FRACTIONS, COX_RADII, Grain, connected_bodies, default_radius_range,
                                    generate_cox_grains, grain_fractions, random_grains, volume_fractions, voxelise)
from warpsph.io.params import ParameterError
from warpsph.io.phases import COX_PHASES, PhaseTable, load_phases

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "cox_phases.toml"

CLAY = """
[materials.clay]
youngs-modulus = 5e9
poisson-ratio = 0.3
density = 2350
"""


def refused(name, call, *fragments):
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.name == name
    assert "\n" not in str(error.value)
    for fragment in fragments:
        assert fragment in str(error.value), str(error.value)


def test_example_file_is_the_default():
    table = load_phases(EXAMPLE)
    assert table == COX_PHASES
    # dict equality ignores order, and the order numbers the materials
    assert list(table.materials) == list(COX_PHASES.materials) == ["clay", "quartz", "calcite"]
    assert table.rigid_labels == (2, 3)
    assert COX_PHASES.material_of(1).youngs_modulus * COX_PHASES.material_of(1).initial_failure_strain == \
        pytest.approx(2.0e6)  # the documented tensile strength


def phase_file(tmp_path, text):
    path = tmp_path / "phases.toml"
    path.write_text(text)
    return lambda: load_phases(path)


@pytest.mark.parametrize("text, name, fragment", [
    ('[phases]\nx = "clay"\n' + CLAY, "phases.phases", "integer labels"),
    ('[phases]\n1 = "clay"\n2 = "quartz"\n' + CLAY, "phases.phases.2", "quartz"),
    ('[phases]\n1 = "clay"\n' + CLAY + '[materials.quartz]\nkind = "rigid"\ndensity = 2650\n',
     "phases.materials.quartz", "a material with no label"),
    ('[phases]\n1 = "clay"\n2 = "quartz"\n' + CLAY + '[materials.quartz]\nkind = "rigid"\ndensity = 2650\n'
     'youngs-modulus = 94.5e9\n', "phases.materials.quartz.youngs-modulus", "rigid"),
    ('[phases]\n1 = "clay"\n2 = "quartz"\n' + CLAY + '[materials.quartz]\nkind = "rigid"\n',
     "phases.materials.quartz.density", "rigid"),
    ('[phases]\n1 = "clay"\n' + CLAY + 'colour = "grey"\n', "phases.materials.clay.colour", "youngs-modulus"),
    ('[phases]\n1 = "clay"\n' + CLAY.replace("0.3", "0.6"), "phases.materials.clay.poisson-ratio", "(-1, 0.5)"),
    ('[phases]\n1 = "clay"\n' + CLAY.replace("2350", '"heavy"'), "phases.materials.clay.density", "number"),
    ('[phases]\n1 = "clay"\n' + CLAY.replace("density = 2350", ""), "phases.materials.clay.density", "elastic"),
    ('[phases]\n1 = "clay"\n' + CLAY + 'damage-model = "1"\n', "phases.materials.clay.initial-failure-strain",
     "damage-model 1"),
    ('[phases]\n1 = "clay"\n' + CLAY + 'critical-failure-strain = 2e-3\n',
     "phases.materials.clay.critical-failure-strain", "damage-model is 1 or 2"),
    ('[phases]\n1 = "clay"\n' + CLAY + 'kind = "plastic"\n', "phases.materials.clay.kind", "rigid"),
    ('[phases]\n1 = "clay"\n' + CLAY + '[grains]\nn = 3\n', "phases.grains", "[phases]"),
    ('[phases\n', "phases", "valid TOML"),
])
def test_phase_file_refusals(tmp_path, text, name, fragment):
    refused(name, phase_file(tmp_path, text), fragment)


def test_phase_file_missing(tmp_path):
    refused("phases", lambda: load_phases(tmp_path / "none.toml"), "readable")


def test_phase_table_check():
    COX_PHASES.check([0, 1, 2, 3], void_label=0)
    refused("phases", lambda: COX_PHASES.check(np.array([0, 1, 7]), void_label=0), "label 7")
    refused("void_label", lambda: COX_PHASES.check([1, 2], void_label=1), "clay")
    image = np.array([0, 1, 3, 2, 1], np.uint8).reshape(1, 1, 5)
    np.testing.assert_array_equal(COX_PHASES.material_ids(image), [[[-1, 0, 2, 1, 0]]])
    refused("phases.phases.1", lambda: PhaseTable(labels={1: "clay"}, materials={}), "[materials.NAME]")


def pair_gaps(grains):
    centres = np.array([g.centre for g in grains])
    radii = np.array([g.radius for g in grains])
    gaps = np.sqrt(((centres[:, None] - centres[None]) ** 2).sum(axis=2)) - radii[:, None] - radii[None]
    np.fill_diagonal(gaps, np.inf)
    return gaps


def test_random_grains_seeded_and_apart():
    edge, gap = 96e-6, 1.5e-6
    grains = random_grains(edge, COX_FRACTIONS, gap=gap, seed=3)
    assert grains == random_grains(edge, COX_FRACTIONS, gap=gap, seed=3)
    assert grains != random_grains(edge, COX_FRACTIONS, gap=gap, seed=4)
    assert pair_gaps(grains).min() >= gap
    centres = np.array([g.centre for g in grains])
    radii = np.array([g.radius for g in grains])
    assert centres.min() >= 0 and centres.max() <= edge
    assert radii.min() >= 5e-6 and radii.max() <= 25e-6
    assert {g.label for g in grains} == set(COX_FRACTIONS)


def test_random_grains_reach_their_fractions():
    # each phase ends within half a smallest grain of its target (1.3e-4 of this box); voxelising
    # radii of 4-10 voxels moves each grain's volume by a surface term of either sign
    edge, dx = 128e-6, 1e-6
    grains = random_grains(edge, COX_FRACTIONS, radius_range=(4e-6, 10e-6), gap=dx, seed=1)
    fractions = volume_fractions(voxelise(grains, (128, 128, 128), dx))
    for label, target in COX_FRACTIONS.items():
        assert fractions[label] == pytest.approx(target, abs=2e-3), label
    assert fractions[1] == pytest.approx(1 - sum(COX_FRACTIONS.values()), abs=3e-3)


def test_random_grains_refusals():
    refused("fractions", lambda: random_grains(100e-6, {2: 0.2, 3: 0.15, 0: 0.04}), "0.38")
    refused("fractions[2]", lambda: random_grains(100e-6, {2: -0.1}))
    refused("radius_range", lambda: random_grains(100e-6, {2: 0.1}, radius_range=(0.0, 5e-6)))
    refused("radius_range", lambda: random_grains(100e-6, {2: 0.1}, radius_range=(6e-6, 5e-6)))
    refused("edge", lambda: random_grains(-1.0, {2: 0.1}))
    refused("gap", lambda: random_grains(100e-6, {2: 0.1}, gap=-1e-6))
    refused("seed", lambda: random_grains(100e-6, {2: 0.1}, seed=-1), ">= 0")
    # a gap as wide as the grains leaves no room for a third of the box: every pass jams
    refused("fractions[2]", lambda: random_grains(60e-6, {2: 0.35}, radius_range=(5e-6, 6e-6), gap=5e-6,
                                                  attempts=200), "jammed with", "radii 5e-06 to 6e-06 m")


def in_box_fractions(grains, edge, n=256):
    """label -> in-box volume fraction of the spheres: a cut grain's volume is the integral over
    x and z (n midpoints each) of its chord along y clipped to the box, written here apart from
    the generator's (which takes 64), within 2e-4 of a grain's volume against Monte Carlo."""
    out = {}
    for g in grains:
        c, r = np.asarray(g.centre), g.radius
        if np.all(c - r >= 0) and np.all(c + r <= edge):
            volume = 4.0 / 3.0 * np.pi * r**3
        else:
            (x0, x1), (z0, z1) = [(max(0.0, c[i] - r), min(edge, c[i] + r)) for i in (0, 2)]
            x = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
            z = z0 + (np.arange(n) + 0.5) * (z1 - z0) / n
            half = np.sqrt(np.clip(r**2 - (x[:, None] - c[0]) ** 2 - (z[None, :] - c[2]) ** 2, 0.0, None))
            chord = np.clip(c[1] + half, 0, edge) - np.clip(c[1] - half, 0, edge)
            volume = chord.sum() * (x1 - x0) * (z1 - z0) / n**2
        out[g.label] = out.get(g.label, 0.0) + volume / edge**3
    return out


def test_default_radii_follow_the_box_and_the_voxels():
    dx = 1e-6
    assert default_radius_range(64 * dx, dx) == COX_RADII == (5e-6, 25e-6)  # the 64 um box keeps 5-25 um as it is
    assert default_radius_range(128 * dx, dx) == COX_RADII
    for n in range(16, 64):
        r_min, r_max = default_radius_range(n * dx, dx)
        assert r_max == pytest.approx(25 / 64 * n * dx, rel=1e-12)  # rounding of the scale
        assert r_min == pytest.approx(max(r_max / 5, 2.5 * dx), rel=1e-12)
    # coarse voxels: 2.5 to 6.25 voxels, not the 1.25 to 6.25 that 5-25 um would be at 4 um
    assert np.allclose(default_radius_range(24 * 4e-6, 4e-6), (10e-6, 25e-6), rtol=1e-12)
    assert np.allclose(default_radius_range(24 * 10e-6, 10e-6), (25e-6, 62.5e-6), rtol=1e-12)
    r_min, r_max = default_radius_range(6 * dx, dx)  # no room for 2.5 voxels beside 6.25: both 25/64 of the edge
    assert r_min == r_max == pytest.approx(25 / 64 * 6 * dx, rel=1e-12)


@pytest.mark.parametrize("voxels", [16, 24, 32, 48, 64])
def test_default_grains_pack_every_box_and_seed(voxels):
    """generate_cox_grains at its defaults (1 um voxels, the box's radii, a gap of sqrt(3) voxels)
    places the default fractions for seeds 0-19, grains apart and inside their radii."""
    dx = 1e-6
    edge = voxels * dx
    r_min, r_max = default_radius_range(edge, dx)
    for seed in range(20):
        grains, labels = generate_cox_grains(edge, dx, seed)
        reached = in_box_fractions(grains, edge)
        for label, target in COX_FRACTIONS.items():
            # each phase ends within half a smallest grain of its target: 8e-3 of a 16^3 box of
            # 2.5-voxel grains, less in larger boxes
            assert reached.get(label, 0.0) == pytest.approx(target, abs=0.01), (voxels, seed, label)
            # the generator's 64 midpoints against these 256: 5e-4 of a grain, a few grains cut
            assert grain_fractions(grains, edge).get(label, 0.0) == pytest.approx(reached.get(label, 0.0), abs=2e-4)
        assert pair_gaps(grains).min() >= np.sqrt(3) * dx, (voxels, seed)
        radii = np.array([g.radius for g in grains])
        assert radii.min() >= r_min and radii.max() <= r_max
        assert labels.shape == (voxels,) * 3


def test_the_study_settings_pack_every_seed():
    """24^3 voxels of 4 um, radii 8-20 um (2-5 voxels) and a gap of sqrt(3) voxels: the gap makes
    each small grain exclude two to three times its volume, and 13 of seeds 0-19 jam in the plain
    pass; the free-space passes place every one, reproducibly."""
    edge, radii, gap = 9.6e-5, (8e-6, 2e-5), 6.9282e-6
    for seed in range(20):
        grains = random_grains(edge, COX_FRACTIONS, radii, gap, seed)
        reached = in_box_fractions(grains, edge)
        for label, target in COX_FRACTIONS.items():
            # each phase ends within half a smallest grain of its target, 1.2e-3 of this box; the
            # generator's cut-grain integral differs from this one by under 1e-4 of the box
            assert reached[label] == pytest.approx(target, abs=1.3e-3), (seed, label)
        assert pair_gaps(grains).min() >= gap
        r = np.array([g.radius for g in grains])
        assert r.min() >= radii[0] and r.max() <= radii[1]
    assert random_grains(edge, COX_FRACTIONS, radii, gap, 0) == random_grains(edge, COX_FRACTIONS, radii, gap, 0)


def test_voxelise_against_each_voxel():
    dx = 1e-6
    grains = [Grain((3.2e-6, 5.1e-6, 2.6e-6), 2.4e-6, 2), Grain((0.5e-6, 0.2e-6, 8.9e-6), 3.1e-6, 3),
              Grain((11.0e-6, 7.5e-6, 5.0e-6), 1.7e-6, 0)]  # the last two cut by the faces
    shape = (10, 8, 12)  # (z, y, x), non-cubic
    labels = voxelise(grains, shape, dx, background=1)
    z, y, x = np.meshgrid(*[(np.arange(n) + 0.5) * dx for n in shape], indexing="ij")
    expected = np.ones(shape, np.uint8)
    for g in grains:
        expected[(x - g.centre[0]) ** 2 + (y - g.centre[1]) ** 2 + (z - g.centre[2]) ** 2 < g.radius ** 2] = g.label
    np.testing.assert_array_equal(labels, expected)
    assert labels[2, 5, 3] == 2  # the first grain's centre voxel, indexed (z, y, x)
    refused("shape", lambda: voxelise(grains, (10, 8), dx))
    refused("voxel_size", lambda: voxelise(grains, shape, 0.0))


def bodies_by_search(labels, rigid):
    """Body ids by breadth-first search over the 26 neighbours, numbered in C order."""
    bodies = np.full(labels.shape, -1)
    count = 0
    steps = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)]
    for start in np.ndindex(labels.shape):
        if labels[start] not in rigid or bodies[start] >= 0:
            continue
        bodies[start] = count
        queue = deque([start])
        while queue:
            voxel = queue.popleft()
            for step in steps:
                other = tuple(v + s for v, s in zip(voxel, step))
                if all(0 <= o < n for o, n in zip(other, labels.shape)) and bodies[other] < 0 \
                        and labels[other] == labels[start]:
                    bodies[other] = count
                    queue.append(other)
        count += 1
    return bodies, count


@pytest.mark.parametrize("seed", range(4))
def test_connected_bodies_against_search(seed):
    rng = np.random.default_rng(seed)
    # sparse labels make many small bodies, many of them joined only along an edge or a corner
    labels = rng.choice(4, size=(9, 11, 13), p=[0.6, 0.1, 0.15, 0.15]).astype(np.uint8)
    bodies, count = connected_bodies(labels, (2, 3))
    expected, expected_count = bodies_by_search(labels, {2, 3})
    assert count == expected_count
    np.testing.assert_array_equal(bodies, expected)


def test_connected_bodies_corner_and_labels():
    labels = np.zeros((3, 3, 5), np.uint8)
    labels[0, 0, 0] = labels[1, 1, 1] = 2  # touching at a corner only: one body
    labels[2, 2, 2] = 3  # touches that body's corner with another label: a second body
    labels[0, 2, 4] = 2  # alone
    bodies, count = connected_bodies(labels, [2, 3])
    assert count == 3
    assert bodies[0, 0, 0] == bodies[1, 1, 1] == 0 and bodies[0, 2, 4] == 1 and bodies[2, 2, 2] == 2
    assert (bodies[labels == 0] == -1).all()
    assert connected_bodies(labels, [])[1] == 0


def test_touching_grains():
    dx = 1e-6
    one = [Grain((5e-6, 5e-6, 5e-6), 3e-6, 2), Grain((11e-6, 5e-6, 5e-6), 3e-6, 2)]
    two = [one[0], Grain((11e-6, 5e-6, 5e-6), 3e-6, 3)]
    assert connected_bodies(voxelise(one, (10, 10, 16), dx), [2, 3])[1] == 1
    assert connected_bodies(voxelise(two, (10, 10, 16), dx), [2, 3])[1] == 2
    # one voxel apart along a diagonal, two grains own corner-touching voxels and join; sqrt(3)
    # voxels (the centre distance of corner-touching voxels) keep them apart
    centre, radius = np.full(3, 5.25e-6), 3e-6
    for gap, count in [(dx, 1), (np.sqrt(3) * dx, 2)]:
        pair = [Grain(tuple(centre), radius, 2), Grain(tuple(centre + (2 * radius + gap) / np.sqrt(3)), radius, 2)]
        assert connected_bodies(voxelise(pair, (16, 16, 16), dx), [2])[1] == count, gap


def test_generate_cox_grains():
    dx = 2e-6
    grains, labels = generate_cox_grains(64e-6, dx, seed=0)
    assert labels.shape == (32, 32, 32)
    assert set(np.unique(labels)) <= {0, 1, 2, 3}
    assert pair_gaps(grains).min() >= np.sqrt(3) * dx
    # sqrt(3) voxels apart, no two grains share a body: one body per rigid grain with a voxel
    rigid = [g for g in grains if g.label in COX_PHASES.rigid_labels]
    shown = sum(bool((voxelise([g], labels.shape, dx, background=255) != 255).any()) for g in rigid)
    assert connected_bodies(labels, COX_PHASES.rigid_labels)[1] == shown
    refused("voxel_size", lambda: generate_cox_grains(64e-6, 3e-6))
    refused("fractions", lambda: generate_cox_grains(64e-6, 2e-6, fractions={1: 0.1}), "background")
