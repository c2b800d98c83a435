"""The sphere studies (SOLIDS.md 1.1, 1.4, 1.9): specimen runs against the closed-form sphere in
an infinite matrix, their summaries and figures.

``warpsph study cavity``: a spherical pore in a box of half-width 2.5 radii held on its outer
layers at the exact far field (``--boundary exact --relax``), matrix nu = 0.2 and 0.3, pore
radius a = 4 and 8 voxels (16 on a GPU); and the same pore (nu = 0.3, a = 4) between
velocity-driven grips with free sides (``--boundary grips --relax``) in boxes of half-width 2.5,
4 and 5 radii, which shows the error a finite box leaves. ``warpsph study inclusion``: an elastic
sphere 3x stiffer and 3x softer than the matrix (E_m = 5 GPa, nu = 0.25 on both sides, one
density), exact far field, a = 4 and 8 (16 on a GPU), the inclusion's mean strain against
Eshelby's.

Each case is one ``warpsph scenario specimen`` process run by :func:`warpsph.study.run_cases`
(reused when its directory holds a completed run of the same arguments), written under
``out/study/<study>/<case>/`` with its final state as the last VTU frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from warpsph.output import write_json
from warpsph.study import Case, run_cases, study_directory

EXACT_HALF_WIDTH = 2.5
"""Box half-width of the exact-boundary cases, in sphere radii (edge = 5 a voxels)."""
GRIP_END_STRAIN = 5.0e-5
"""The grips' end strain: about 0.2 MPa in the clay matrix (E = 5 GPa), so the pore's 2 S peak
stays far below the 1.5 MPa tensile strength: elastic, as the exact solution is."""
GRIP_POISSON = 0.3
SPHERE_FRAMES = 1
"""VTU frames after t = 0: the final (relaxed) state is all the measures and figures read."""
INCLUSION_POISSON = 0.25
INCLUSION_CONTRASTS = {"3x-stiffer": 3.0, "3x-softer": 1.0 / 3.0}
"""E_i / E_m of the inclusion study's two spheres."""
MATRIX_YOUNGS_MODULUS = 5.0e9
"""The specimen's default matrix E [Pa] (scenarios.specimen.CLAY_MATRIX), named for the inclusion's."""
MATRIX_DENSITY = 2350.0
"""The specimen's default matrix density [kg/m^3]; the inclusion's is the same."""


@dataclass(frozen=True)
class SphereSize:
    """The resolutions and boxes a sphere study runs."""

    radii: tuple[int, ...]
    """Sphere radius a in voxels of the exact-boundary cases."""
    poisson: tuple[float, ...]
    """Matrix Poisson's ratios of the cavity's exact-boundary cases."""
    grip_half_widths: tuple[float, ...]
    """Box half-widths (in radii) of the cavity's grips cases."""
    grip_radius: int = 4
    """a in voxels of the grips cases."""
    grip_loading_transits: float | None = None
    """Loading time of the grips cases in P-wave transits of the box (None: the scenario's 20)."""


SPHERE_SIZES = {
    # the test suite's form: one resolution, one nu, the smallest box, a quick load of the grips
    "short": SphereSize(radii=(4,), poisson=(0.3,), grip_half_widths=(2.5,), grip_loading_transits=5.0),
    "cpu": SphereSize(radii=(4, 8), poisson=(0.2, 0.3), grip_half_widths=(2.5, 4.0, 5.0)),
    "gpu": SphereSize(radii=(4, 8, 16), poisson=(0.2, 0.3), grip_half_widths=(2.5, 4.0, 5.0)),
}


def resolve_size(size: str, device: str) -> str:
    """'paper' is the largest form the device runs in reasonable time: 'gpu' on a CUDA device
    (a = 16), 'cpu' on the CPU; the other names are themselves."""
    if size == "paper":
        return "gpu" if device.startswith("cuda") else "cpu"
    if size not in SPHERE_SIZES:
        raise ValueError(f"unknown sphere study size {size!r}")
    return size


def _edge(a: int, half_width: float) -> int:
    return int(round(2.0 * half_width * a))


def _grip_rate(flags: list[str], transits: float) -> list[str]:
    """--strain-rate that applies the end strain in `transits` P-wave transits of the box."""
    from warpsph.flags import parse
    from warpsph.scenarios.specimen import SpecimenParameters

    setup = parse(SpecimenParameters, flags)
    return ["--strain-rate", f"{setup.end_strain / (transits * setup.transit_time):.9g}"]


def cavity_cases(z: SphereSize, extra: list[str]) -> list[Case]:
    cases = []
    for nu in z.poisson:
        for a in z.radii:
            flags = ["--generate", "cavity", "--radius-voxels", str(a), "--edge-voxels",
                     str(_edge(a, EXACT_HALF_WIDTH)), "--boundary", "exact", "--relax",
                     "--matrix-poisson-ratio", f"{nu:g}"] + extra
            cases.append(Case(f"a{a}_nu{nu:g}_exact", flags, {"a": a, "nu": nu, "boundary": "exact",
                                                               "half_width": EXACT_HALF_WIDTH,
                                                               "group": f"exact far field, nu = {nu:g}"},
                              scenario="specimen", frames=SPHERE_FRAMES))
    a = z.grip_radius
    for w in z.grip_half_widths:
        flags = ["--generate", "cavity", "--radius-voxels", str(a), "--edge-voxels", str(_edge(a, w)),
                 "--boundary", "grips", "--relax", "--end-strain", f"{GRIP_END_STRAIN:g}",
                 "--matrix-poisson-ratio", f"{GRIP_POISSON:g}"] + extra
        if z.grip_loading_transits is not None:
            flags += _grip_rate(flags, z.grip_loading_transits)
        cases.append(Case(f"a{a}_nu{GRIP_POISSON:g}_grips_w{w:g}", flags,
                          {"a": a, "nu": GRIP_POISSON, "boundary": "grips", "half_width": w,
                           "group": f"grips, nu = {GRIP_POISSON:g}"}, scenario="specimen", frames=SPHERE_FRAMES))
    return cases


def inclusion_cases(z: SphereSize, extra: list[str]) -> list[Case]:
    cases = []
    for tag, contrast in INCLUSION_CONTRASTS.items():
        for a in z.radii:
            flags = ["--generate", "inclusion", "--radius-voxels", str(a), "--edge-voxels",
                     str(_edge(a, EXACT_HALF_WIDTH)), "--boundary", "exact", "--relax",
                     "--matrix-youngs-modulus", f"{MATRIX_YOUNGS_MODULUS:.9g}",
                     "--matrix-poisson-ratio", f"{INCLUSION_POISSON:g}",
                     "--inclusion-youngs-modulus", f"{contrast * MATRIX_YOUNGS_MODULUS:.9g}",
                     "--inclusion-poisson-ratio", f"{INCLUSION_POISSON:g}",
                     "--inclusion-density", f"{MATRIX_DENSITY:g}"] + extra
            cases.append(Case(f"a{a}_{tag}", flags, {"a": a, "nu": INCLUSION_POISSON, "boundary": "exact",
                                                      "half_width": EXACT_HALF_WIDTH, "contrast": contrast,
                                                      "group": f"inclusion {tag}"},
                              scenario="specimen", frames=SPHERE_FRAMES))
    return cases


def sphere_cases(name: str, size: str = "cpu", formulation: str = "ulsph") -> list[Case]:
    """The cases of one sphere study at a resolved size ('short', 'cpu' or 'gpu')."""
    z = SPHERE_SIZES[size]
    extra = ["--formulation", formulation] if formulation != "ulsph" else []
    if name == "cavity":
        return cavity_cases(z, extra)
    if name == "inclusion":
        return inclusion_cases(z, extra)
    raise ValueError(f"unknown sphere study {name!r}")


def specimen_cost(case: Case) -> float:
    """Particles x steps of a specimen case: the order to start them in. A relaxed run under the
    exact far field comes to rest a few transits after its ramp (measured: 2 at a = 4), long
    before its planned end; the grips move until their end strain."""
    from warpsph.flags import parse
    from warpsph.scenarios.specimen import SpecimenParameters

    setup = parse(SpecimenParameters, case.args)
    duration = setup.end_time
    if setup.boundary == "exact" and setup.relax:
        duration = min(duration, setup.ramp_time + 2.0 * setup.transit_time)
    return setup.voxels**3 * duration / (setup.numerics.courant * setup.spacing / setup.matrix.p_wave_speed)


def run_sphere_study(name: str, out: Path, device: str, rerun: bool = False, jobs: int | None = None, log=print,
                     size: str = "paper", formulation: str = "ulsph") -> dict:
    """Run (or reuse) a sphere study's cases; returns the cases and where they are."""
    size = resolve_size(size, device)
    directory = study_directory(out, name, formulation)
    cases = sphere_cases(name, size, formulation)
    log(f"study {name} ({size}): {len(cases)} cases on {device} -> {directory}")
    failures = run_cases(cases, directory, device, rerun, jobs, log, cost=specimen_cost)
    if failures:
        raise RuntimeError(f"study {name}: {len(failures)} case(s) failed: " + "; ".join(failures))
    write_json(directory / "study.json", {"study": name, "size": size, "device": device, "formulation": formulation,
                                          "cases": [case.name for case in cases]})
    return {"cases": cases, "directory": directory}
