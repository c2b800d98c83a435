"""The SI unit of a quantity named in a CSV column, a run.json key or a parameter, so that every
plot axis carries one: the unit of the last word of the name that names a kind of quantity
(``centre_time_to_0.28``: time, s; ``at_0.28.width_half_peak``: width, m; ``damage-model``: a
label, -)."""

from __future__ import annotations

import re

UNIT_OF_WORD = {
    "width": "m", "length": "m", "h": "m", "support": "m", "radius": "m", "edge": "m", "gap": "m", "size": "m",
    "spacing": "m", "x": "m", "displacement": "m", "translation": "m",
    "time": "s", "t": "s", "s": "s",
    "velocity": "m/s", "speed": "m/s",
    "rate": "1/s",
    "stress": "Pa", "modulus": "Pa", "pa": "Pa",
    "density": "kg/m^3",
    "energy": "J", "work": "J", "dissipation": "J", "kinetic": "J", "elastic": "J", "dissipated": "J",
    "strain": "-", "damage": "-", "fraction": "-", "ratio": "-", "count": "-", "particles": "-", "layers": "-",
    "model": "-", "misfit": "-", "voxels": "-", "seed": "-", "transits": "-", "alpha": "-", "xsph": "-",
    "hourglass": "-", "courant": "-", "factor": "-", "evaluation": "-", "rotation": "rad", "residual": "-",
}
"""Words that name a kind of quantity, and its SI unit ('-': a pure number or a label)."""


def unit_of(name: str) -> str | None:
    """The SI unit of the quantity ``name`` [the unit's symbol], None where no word of it is known."""
    for word in reversed(re.split(r"[^A-Za-z]+", name.lower())):
        if word in UNIT_OF_WORD:
            return UNIT_OF_WORD[word]
    return None


def axis_label(name: str) -> str:
    """``name [unit]`` for a plot axis, or the name alone where its unit is not known."""
    unit = unit_of(name)
    return f"{name} [{unit}]" if unit else name
