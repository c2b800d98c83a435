"""What a new user sees on a first specimen run: a warning when the loading was not quasi-static
(with the check in run.json and what to change), and a headline whose units fit the size and
whose material count is the materials some particle is made of."""

import json
from pathlib import Path

import numpy as np
import pytest

from warpsph.cli import main

PHASES = Path(__file__).resolve().parents[1] / "docs" / "examples" / "cox_phases.toml"
BOX = ["scenario", "specimen", "--generate", "box", "--edge-voxels", "16", "--device", "cpu", "--quiet"]


@pytest.mark.parametrize("rate, quasi_static", [("8e3", False), (None, True)], ids=["fast", "default-rate"])
def test_a_run_loaded_too_fast_warns_and_says_what_to_change(tmp_path, capsys, rate, quasi_static):
    """The 16^3 box pulled at 8e3 /s (its end strain in about 10 P-wave transits) carries kinetic
    energy several per cent of the elastic before its peak, over the 1% of a quasi-static
    loading; at the default rate (40 transits), under it."""
    out = tmp_path / "box"
    args = [*BOX, "--out", str(out)] + (["--strain-rate", rate] if rate else [])
    assert main(args) == 0
    check = json.loads((out / "run.json").read_text())["checks"]["quasi_static_loading"]
    assert check["held"] is quasi_static and (check["value"] < 0.01) is quasi_static
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warpsph: warning")]
    if quasi_static:
        assert not warnings
    else:
        assert len(warnings) == 1 and "not quasi-static" in warnings[0] and "--strain-rate" in warnings[0]


def test_the_headline_counts_the_materials_present_and_gives_voxels_in_micrometres(tmp_path, capsys):
    """An image of two labels (pores and clay) under a phase table of three materials: one
    material, clay, and dx in um, not '0.001 mm'."""
    image = np.ones((8, 8, 8), np.uint8)
    image[3:5, 3:5, 3:5] = 0
    np.save(tmp_path / "two_labels.npy", image)
    assert main(["scenario", "specimen", "--image", str(tmp_path / "two_labels.npy"), "--voxel-size", "1e-6",
                 "--phases", str(PHASES), "--end-strain", "1e-5", "--device", "cpu",
                 "--out", str(tmp_path / "image")]) == 0
    headline = capsys.readouterr().err.splitlines()[0]
    assert "of 1 material," in headline and "dx = 1 um" in headline, headline
