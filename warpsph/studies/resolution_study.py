"""The paper's claim in 3D, measured: one grain microstructure in physical units, voxelised afresh
at several resolutions and pulled to failure at a fixed smoothing length h, and again at a fixed
h/dx (the control). If damage localises over a width set by h and not by dx, the fixed-h runs'
peak stress, strain at the peak, damage dissipation and damaged volume agree across resolutions
better than the control's.

The runs are ordinary ``warpsph scenario specimen --generate grains`` output directories (or
their run.json and response.csv copied side by side as ``NAME_run.json``, ``NAME_response.csv``,
as tools/gpu/microstructure.sh brings them back). :func:`summarise` reads them; :func:`markdown` writes
the table docs/validation.md shows.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

FIXED_STRAIN = 6.0e-4
"""Applied strain at which the damage dissipation and the damaged volume are compared [-]: past
every run's peak (a few 1e-4 for the clay's eps_t0 = 4e-4), before the end strain."""


def load_case(directory: Path, name: str) -> tuple[dict, dict]:
    """run.json and response.csv (columns by name) of one case: DIR/NAME/ or DIR/NAME_*."""
    directory = Path(directory)
    inside = directory / name
    run = inside / "run.json" if inside.is_dir() else directory / f"{name}_run.json"
    response = inside / "response.csv" if inside.is_dir() else directory / f"{name}_response.csv"
    table = np.genfromtxt(response, delimiter=",", names=True)
    return json.loads(run.read_text()), {key: np.asarray(table[key], np.float64) for key in table.dtype.names}


def measure(record: dict, response: dict, fixed_strain: float = FIXED_STRAIN) -> dict:
    """One case's measures: peak mean stress [Pa], strain at the peak, damage dissipation per unit
    volume [J/m^3] and damaged volume fraction at ``fixed_strain`` (interpolated in the response),
    and the run's cost."""
    derived = record["derived"]
    strain, stress = response["applied_strain"], response["axial_stress"]
    peak = int(np.argmax(stress))
    volume = float(np.prod(derived["extent"]))
    if strain[-1] < fixed_strain:
        raise ValueError(f"the run ends at strain {strain[-1]:.3g} < the fixed strain {fixed_strain:.3g}")
    return {
        "voxels": int(derived["image_shape"][0]), "spacing": derived["spacing"],
        "support_radius": derived["support_radius"], "support_over_spacing": derived["support_over_spacing"],
        "particles": derived["particles_total"], "bodies": derived["bodies"],
        "peak_stress": float(stress[peak]), "strain_at_peak": float(strain[peak]),
        "dissipation_density": float(np.interp(fixed_strain, strain, response["damage_dissipation"])) / volume,
        "damaged_volume_fraction": float(np.interp(fixed_strain, strain, response["damaged_volume_fraction"])),
        "kinetic_over_elastic_to_peak": record["response"].get("kinetic_over_elastic_to_peak"),
        "steps": derived["steps"], "wall_time_s": record.get("loop_wall_time_s"),
        "particle_steps_per_s": record.get("particle_steps_per_s"), "device": record.get("device_name")
        or record.get("device"),
    }


MEASURES = ("peak_stress", "strain_at_peak", "dissipation_density", "damaged_volume_fraction")


def spread(values) -> float:
    """(max - min) / mean [-]: how far apart a measure's resolutions are."""
    values = np.asarray(values, np.float64)
    return float((values.max() - values.min()) / abs(values.mean()))


def summarise(directory: Path, groups: dict[str, list[str]], fixed_strain: float = FIXED_STRAIN) -> dict:
    """groups: label -> case names (in resolution order), e.g. {"fixed h": [...], "fixed h/dx": [...]}.
    Each group's cases' measures and each measure's spread; the verdict compares the first group's
    spreads with the second's and the peak stress's with the 5% goal."""
    out = {"fixed_strain": fixed_strain, "groups": {}}
    for label, names in groups.items():
        cases = {name: measure(*load_case(directory, name), fixed_strain) for name in names}
        out["groups"][label] = {"cases": cases,
                                "spreads": {m: spread([c[m] for c in cases.values()]) for m in MEASURES}}
    first, second = list(out["groups"].values())[:2]
    out["verdict"] = {
        "peak_stress_spread_within_5_percent": first["spreads"]["peak_stress"] <= 0.05,
        "narrower_than_the_control": {m: first["spreads"][m] < second["spreads"][m] for m in MEASURES},
    }
    return out


def markdown(summary: dict) -> str:
    """The cases and spreads as a Markdown table."""
    lines = ["| group | voxels | dx [um] | support [um] (voxels) | particles | peak stress [MPa] | strain at peak "
             f"| dissipation at {summary['fixed_strain']:.1e} [J/m^3] | damaged volume | KE/elastic to peak |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for label, group in summary["groups"].items():
        for case in group["cases"].values():
            lines.append(f"| {label} | {case['voxels']}^3 | {case['spacing'] * 1e6:.3g} | "
                         f"{case['support_radius'] * 1e6:.3g} ({case['support_over_spacing']:.3g}) | "
                         f"{case['particles']} | {case['peak_stress'] / 1e6:.4g} | {case['strain_at_peak']:.3g} | "
                         f"{case['dissipation_density']:.4g} | {case['damaged_volume_fraction']:.3g} | "
                         f"{case['kinetic_over_elastic_to_peak']:.2g} |")
        s = group["spreads"]
        lines.append(f"| **{label}: spread** | | | | | **{100 * s['peak_stress']:.1f}%** | "
                     f"**{100 * s['strain_at_peak']:.1f}%** | **{100 * s['dissipation_density']:.1f}%** | "
                     f"**{100 * s['damaged_volume_fraction']:.1f}%** | |")
    return "\n".join(lines) + "\n"
