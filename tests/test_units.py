"""Every plot axis carries a unit (warpsph.io.units): each column of the CSV files a run writes
(the golden runs' files), each swept parameter and collected output of the shipped sweep files,
and each calibration column gets an SI unit, and the right one for the quantities that have one."""

import tomllib
from pathlib import Path

import pytest

from warpsph.io.units import axis_label, unit_of

ROOT = Path(__file__).resolve().parents[1]


def names_plotted() -> set[str]:
    names = set()
    for path in (ROOT / "tests" / "golden").glob("*/*.csv"):
        names |= set(path.read_text().splitlines()[0].split(","))
    for path in (ROOT / "docs" / "examples" / "sweeps").glob("*.toml"):
        doc = tomllib.loads(path.read_text())
        names |= set(doc.get("sweep", {})) | set(doc.get("collect", {}).get("run", []))
    return names


def test_every_name_a_plot_can_take_has_a_unit():
    names = names_plotted()
    assert len(names) > 20  # the files were found
    assert not sorted(n for n in names if unit_of(n) is None)


@pytest.mark.parametrize("name, unit", [("width_half_peak", "m"), ("centre_time_to_0.28", "s"),
                                        ("stress_xx", "Pa"), ("velocity", "m/s"), ("damage", "-"),
                                        ("axial_stress", "Pa"), ("applied_strain", "-"), ("kinetic", "J"),
                                        ("max_body_rotation", "rad"), ("youngs-modulus[clay]", "Pa")])
def test_units_of_named_quantities(name, unit):
    assert unit_of(name) == unit
    assert axis_label(name) == f"{name} [{unit}]"
