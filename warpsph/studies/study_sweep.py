"""A study's cases as a sweep file, for `warpsph study NAME --write-sweep FILE` (warpsph.parallel.sweep)."""

from __future__ import annotations

from warpsph.studies.study import SPECIMEN_STUDIES, study_cases
from warpsph.studies.study_spheres import sphere_cases
from warpsph.parallel.sweep import sweep_toml


def study_sweep_file(name: str, size: str, formulation: str, device: str) -> str:
    """The study's cases as a sweep file of explicit [[case]] tables, with the flags each case
    runs with on this device."""
    cases = sphere_cases(name, size) if name in SPECIMEN_STUDIES else study_cases(name, size, formulation)
    scenario = cases[0].scenario
    flags = [(c.name, c.args + ["--device", device, "--frames", str(c.frames)]) for c in cases]
    return (f"# warpsph study {name} --size {size} --formulation {formulation} as a sweep on {device}\n"
            + sweep_toml(scenario, flags, collect=["width_half_peak", "width_above_1e-3"] if scenario == "bar" else []))
