"""`warpsph plot` on a specimen run: three real, non-blank PNGs from a tiny run through the real
CLI; a bar run still gets profiles.png; a directory that is neither gets one error line, exit 2."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
from PIL import Image

from warpsph.cli import main
from warpsph.studies.plot_specimen import (DAMAGE_MAP, VOID, Lattice, phase_edges, plot_isosurface, plot_slices,
                                          read_response, slice_layers)

# 12^3 voxels with the default inclusion (radius 3 voxels), pulled fast (167 steps, about a second
# on a 2-core CPU): the matrix past eps_tu, so the run damages.
SPECIMEN = ["scenario", "specimen", "--generate", "inclusion", "--inclusion-youngs-modulus", "94.5e9",
            "--inclusion-poisson-ratio", "0.074", "--inclusion-density", "2650", "--edge-voxels", "12",
            "--end-strain", "4e-3", "--strain-rate", "2e6", "--ramp-transits", "1", "--frames", "3",
            "--device", "cpu", "--quiet"]
PICTURES = {"damage_slices.png": (1400, 500), "damage_isosurface.png": (1400, 1100), "response.png": (900, 600)}
"""Each picture's size at least [pixels]: width, height."""


def _cli(argv) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with redirect_stdout(stdout), redirect_stderr(stderr):
        code = main(argv)
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="module")
def specimen(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot") / "specimen"
    code, _, stderr = _cli([*SPECIMEN, "--out", str(out)])
    assert code == 0, stderr
    return out


def _pixels(path) -> np.ndarray:
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(path).convert("RGB"))


def _distinct_colours(pixels: np.ndarray) -> np.ndarray:
    """The distinct RGB colours of an image, (k, 3) (packed into one integer: unique over rows is slow)."""
    packed = np.unique(pixels.reshape(-1, 3).astype(np.int32) @ np.array([1 << 16, 1 << 8, 1]))
    return np.stack([packed >> 16, (packed >> 8) & 255, packed & 255], axis=1)


def test_plot_writes_three_pictures_of_a_specimen(specimen, tmp_path, capfd):
    """Three PNGs into --output, one printed line each; real pictures of the size asked for, shaded
    (many colours), the damaged region present on the slices, the peak damage reached."""
    capfd.readouterr()
    code, stdout, stderr = _cli(["plot", str(specimen), "--output", str(tmp_path / "pictures")])
    assert code == 0 and stderr == "", stderr
    assert capfd.readouterr().err == ""  # VTK's native logger too: nothing about the missing display
    lines = stdout.splitlines()
    assert [line.split()[0] for line in lines] == [str(tmp_path / "pictures" / name) for name in PICTURES]
    assert "(D = 0.5)" in lines[1]  # this run's damage reaches the default level
    for name, (width, height) in PICTURES.items():
        pixels = _pixels(tmp_path / "pictures" / name)
        assert pixels.shape[1] >= width and pixels.shape[0] >= height, (name, pixels.shape)
        assert len(_distinct_colours(pixels)) > 200, name  # text, lines and shading, not one flat fill
    import matplotlib

    # The damage map's colours above D = 0.5 (imshow's nearest-voxel pixels are exact map colours).
    damaged = matplotlib.colormaps[DAMAGE_MAP](np.linspace(0.5, 1.0, 128))[:, :3] * 255
    colours = _distinct_colours(_pixels(tmp_path / "pictures" / "damage_slices.png")).astype(float)
    near = np.linalg.norm(colours[:, None, :] - damaged[None, :, :], axis=-1).min(axis=1) < 2.0
    assert near.sum() >= 5, "no voxel with D > 0.5 on the slices of a damaged run"
    record = json.loads((specimen / "run.json").read_text())
    assert record["response"]["final_damaged_volume_fraction"] > 0.05  # what the pictures show is there


def test_plot_defaults_to_the_run_directory(specimen):
    code, stdout, _ = _cli(["plot", str(specimen)])
    assert code == 0
    assert stdout.splitlines()[0] == str(specimen / "damage_slices.png")
    assert all((specimen / name).is_file() for name in PICTURES)


def test_plot_of_a_bar_run_still_writes_profiles_png(tmp_path):
    """The default output of a bar run (tests/test_cli.py checks --output and the PNG itself)."""
    out = tmp_path / "bar"
    code, _, stderr = _cli(["scenario", "bar", "--particles", "21", "--layers", "2", "--h", "0.025", "--frames",
                            "1", "--device", "cpu", "--quiet", "--out", str(out)])
    assert code == 0, stderr
    code, stdout, _ = _cli(["plot", str(out)])
    assert code == 0 and stdout == f"{out / 'profiles.png'}\n"
    assert not (out / "damage_slices.png").exists()


def test_plot_refuses_a_directory_that_holds_no_run(tmp_path):
    code, stdout, stderr = _cli(["plot", str(tmp_path)])
    assert code == 2 and stdout == ""
    assert len(stderr.splitlines()) == 1 and "no readable run.json" in stderr, stderr
    (tmp_path / "run.json").write_text(json.dumps({"scenario": "tunnel"}))
    code, _, stderr = _cli(["plot", str(tmp_path)])
    assert code == 2 and len(stderr.splitlines()) == 1 and "'tunnel'" in stderr, stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]  # nothing written


def test_a_level_never_reached_is_said_and_half_the_peak_drawn(tmp_path):
    """A synthetic lattice whose damage peaks at 0.3: the picture and its note say so."""
    n = 9  # odd: a voxel at the centre holds the peak
    x = np.arange(n) - (n - 1) / 2
    r = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2)
    damage = 0.3 * np.exp(-(r / 3) ** 2)
    phase = np.where(r < 2, 1, 0)
    phase[0, 0, 0] = VOID
    damage[0, 0, 0] = np.nan
    lattice = Lattice(np.full(3, -4e-6), 1e-6, damage, phase, 0.0)
    path, note = plot_isosurface(lattice, 0.5, 0, "synthetic", tmp_path / "iso.png")
    assert note == "peak D 0.3 < 0.5: drawn at D = 0.15"
    assert len(_distinct_colours(_pixels(path))) > 200


def test_phase_edges_follow_the_voxel_faces():
    """A 2 x 2 block of phase 1 in a 4 x 4 slice of unit voxels: its outline is 8 unit segments."""
    phase = np.zeros((4, 4), int)
    phase[1:3, 1:3] = 1
    segments = phase_edges(phase, (0.0, 4.0, 0.0, 4.0))
    assert segments.shape == (8, 2, 2)
    np.testing.assert_allclose(np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1), 1.0)
    assert {tuple(p) for s in segments for p in s} == {(a, b) for a in (1.0, 2.0, 3.0) for b in (1.0, 2.0, 3.0)
                                                        if (a, b) != (2.0, 2.0)}


def test_response_columns_are_read_by_name(tmp_path):
    (tmp_path / "response.csv").write_text("damage_dissipation,t,applied_strain,axial_stress\n1,0,0,0\n2,1e-9,1e-4,5e5\n")
    response = read_response(tmp_path)
    np.testing.assert_array_equal(response["axial_stress"], [0.0, 5e5])
    assert set(response) == {"damage_dissipation", "t", "applied_strain", "axial_stress"}


def test_the_slices_cut_an_off_centre_crack_where_it_is(tmp_path):
    """A crack (D = 1) on the layer x = 3 of a 12^3 lattice loaded along x, over a band of y off
    the centre, and a little damage elsewhere: the panel normal to the load cuts the crack's layer,
    the two along it pass through the damage, not the lattice's centre (layer 6), which missed it."""
    damage = np.zeros((12, 12, 12))
    damage[3, 7:11, :] = 1.0
    damage[9, 2, 2] = 0.2
    phase = np.zeros((12, 12, 12), int)
    layers, kinds = slice_layers(damage, axis=0)
    assert layers[0] == 3 and kinds[0] == "most damaged"
    assert layers[1] == 8 and layers[2] == 5  # centroids: y 8.47 (the band 7-10, the spot at 2), z 5.47
    lattice = Lattice(np.full(3, -5.5e-6), 1e-6, damage, phase, 0.0)
    assert plot_slices(lattice, None, "off-centre crack", tmp_path / "slices.png", axis=0).stat().st_size > 10_000
    # no damage: the centre layers, as before
    assert slice_layers(np.zeros((12, 12, 12)), 0) == ([6, 6, 6], ["mid-slice"] * 3)
