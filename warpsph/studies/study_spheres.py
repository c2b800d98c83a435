"""The sphere studies (docs/theory_specimens.md): specimen runs against the closed-form sphere in
an infinite matrix, their summaries and figures.

``warpsph study cavity``: a spherical pore in a box of half-width 2.5 radii held on its outer
layers at the exact far field (``--boundary exact --relax``), matrix nu = 0.2 and 0.3, pore
radius a = 4 and 8 voxels (16 on a GPU); and the same pore (nu = 0.3, a = 4) between
velocity-driven grips with free sides (``--boundary grips --relax``) in boxes of half-width 2.5,
4 and 5 radii, which shows the error a finite box leaves. ``warpsph study inclusion``: an elastic
sphere 3x stiffer and 3x softer than the matrix (E_m = 5 GPa, nu = 0.25 on both sides, one
density), exact far field, a = 4 and 8 (16 on a GPU), the inclusion's mean strain against
Eshelby's.

Each case is one ``warpsph scenario specimen`` process run by :func:`warpsph.studies.study.run_cases`
(reused when its directory holds a completed run of the same arguments), written under
``out/study/<study>/<case>/`` with its final state as the last VTU frame.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warpsph.studies.study import Case, finish_study, run_cases, study_directory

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
    from warpsph.io.flags import parse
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
    from warpsph.io.flags import parse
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
    return finish_study(name, cases, directory, failures, summarise, sphere_figures,
                        {"size": size, "device": device, "formulation": formulation}, log)


# ---- measures ---------------------------------------------------------------------------------

@dataclass
class SphereRun:
    """A finished specimen case: run.json and its final VTU frame, in float64."""

    record: dict
    reference: np.ndarray
    """Reference positions (n, 3) [m], the sphere's centre at the origin."""
    stress: np.ndarray
    """1st Piola-Kirchhoff stress (n, 3, 3) [Pa]."""
    strain: np.ndarray
    """Strain (n, 3, 3) [-]."""
    material_id: np.ndarray

    @property
    def derived(self) -> dict:
        return self.record["derived"]

    @property
    def axis(self) -> int:
        return "xyz".index(self.record["parameters"]["axis"])

    @property
    def spacing(self) -> float:
        return self.derived["spacing"]

    @property
    def radius(self) -> float:
        """The volume-equivalent radius a (docs/theory_specimens.md, 'Finite boxes and how to compare with SPH' (item
        4)) [m]: what rho = R/a divides by."""
        return self.derived["equivalent_radius"]

    @property
    def support(self) -> float:
        return self.derived["support_radius"]

    @property
    def shell(self) -> float:
        """Thickness of the held layers (grips, or the exact boundary's shell) [m]."""
        return self.derived["grip_layers"] * self.spacing

    @property
    def half_edge(self) -> float:
        return 0.5 * self.derived["edge"]

    @property
    def boundary(self) -> str:
        return self.record["parameters"]["boundary"]

    def rho(self) -> np.ndarray:
        return np.linalg.norm(self.reference, axis=1) / self.radius

    def equator_band(self) -> np.ndarray:
        """Particles within one spacing of the equatorial plane (the two voxel layers beside it)."""
        return np.abs(self.reference[:, self.axis]) < self.spacing

    def axis_band(self) -> np.ndarray:
        """Particles within one spacing of the loading axis (the four voxel lines around it)."""
        x = self.reference
        return np.sqrt(np.maximum(np.einsum("ij,ij->i", x, x) - x[:, self.axis]**2, 0.0)) < self.spacing


def _final_frame(case_dir: Path) -> Path:
    """The last VTU of the run's .pvd (a relaxed run's final state is its last frame)."""
    pvd = next(Path(case_dir).glob("*.pvd"))
    return Path(case_dir) / re.findall(r'file="([^"]+)"', pvd.read_text())[-1]


def load_sphere_run(case_dir: Path) -> SphereRun:
    import meshio

    record = json.loads((Path(case_dir) / "run.json").read_text())
    mesh = meshio.read(_final_frame(case_dir))
    data = mesh.point_data
    return SphereRun(record, np.asarray(data["reference_position"], dtype=np.float64),
                     np.asarray(data["stress"], dtype=np.float64).reshape(-1, 3, 3),
                     np.asarray(data["strain"], dtype=np.float64).reshape(-1, 3, 3),
                     np.asarray(data["material_id"]))


def exact_solution(run: SphereRun, remote_stress: float):
    """The closed-form sphere of the run's volume-equivalent radius under S along its axis
    (warpsph.core.elasticity): cavity or elastic inclusion as the run's."""
    from warpsph.core.elasticity import SphereInMatrix

    params = run.record["parameters"]
    m, inclusion = params["matrix"], params.get("inclusion") if params["generate"] == "inclusion" else None
    return SphereInMatrix(radius=run.radius, youngs_modulus=m["youngs_modulus"], poisson_ratio=m["poisson_ratio"],
                          remote_stress=remote_stress, axis=run.axis,
                          inclusion_youngs_modulus=inclusion["youngs_modulus"] if inclusion else None,
                          inclusion_poisson_ratio=inclusion["poisson_ratio"] if inclusion else None)


def transmitted_stress(run: SphereRun) -> tuple[float, float]:
    """The load the specimen carries, from its own stress: each voxel plane normal to the axis
    clear of the grips by a support carries sum P_aa dx^2; returns (mean over those planes / L^2
    [Pa], (max - min) / mean of the planes [-], zero in static equilibrium). The grips' S: the
    exact solution with this remote stress carries the same load through an infinite plane."""
    x, a, dx = run.reference[:, run.axis], run.axis, run.spacing
    clear = np.abs(x) < run.half_edge - run.shell - run.support
    planes = np.round(x[clear] / dx - 0.5).astype(np.int64)
    forces = np.bincount(planes - planes.min(), weights=run.stress[clear][:, a, a] * dx**2)
    forces = forces[np.bincount(planes - planes.min()) > 0]
    mean = float(forces.mean())
    return mean / (2.0 * run.half_edge) ** 2, float((forces.max() - forces.min()) / mean)


def remote_stress(run: SphereRun) -> float:
    """S: the exact boundary's imposed one, or the grips' transmitted load (transmitted_stress)."""
    if run.boundary == "exact":
        return run.record["verification"]["remote_stress"]
    return transmitted_stress(run)[0]


def stress_checks(run: SphereRun, remote: float) -> dict:
    """run.json's "verification" stress errors recomputed from the final frame, for the grips
    (which do not record them): the same masks and measures (warpsph.core.verification)."""
    from warpsph.core.verification import comparison_masks, stress_errors

    solution = exact_solution(run, remote)
    masks = comparison_masks(run.reference, run.radius, run.support, run.half_edge, run.shell)
    equator = masks["outside"] & run.equator_band()
    return {"remote_stress": remote, "outside": stress_errors(solution, run.reference, run.stress, masks["outside"],
                                                              run.axis),
            "equator": stress_errors(solution, run.reference, run.stress, equator, run.axis) if equator.any() else None}


def _band_peak(run: SphereRun, remote: float) -> tuple[float, float]:
    """The largest sigma_aa / S of the equatorial band at any R (the concentration the SPH field
    shows next to the surface), and the exact field's largest at the same particles."""
    band = run.equator_band() & (run.material_id == 0)
    exact = exact_solution(run, remote).stress(run.reference[band])[:, run.axis, run.axis]
    return float(run.stress[band][:, run.axis, run.axis].max() / remote), float(exact.max() / remote)


def _compared_range(run: SphereRun) -> tuple[float, float]:
    """rho = R/a of the nearest and farthest compared equator particles: the region the equator's
    errors cover (at a = 4 in a 2.5-radius box it is a thin shell near rho = 1.5)."""
    from warpsph.core.verification import comparison_masks

    masks = comparison_masks(run.reference, run.radius, run.support, run.half_edge, run.shell)
    rho = run.rho()[masks["outside"] & run.equator_band()]
    return (float(rho.min()), float(rho.max())) if rho.size else (None, None)


def equator_errors_within(case_dir: Path, low: float, high: float) -> dict:
    """The equator's sigma_aa errors per unit S over its compared particles with low <= rho <= high
    (a common region, to compare resolutions like for like): count, max and RMS."""
    from warpsph.core.verification import comparison_masks

    run = load_sphere_run(case_dir)
    s = remote_stress(run)
    masks = comparison_masks(run.reference, run.radius, run.support, run.half_edge, run.shell)
    rho = run.rho()
    chosen = masks["outside"] & run.equator_band() & (rho >= low) & (rho <= high)
    exact = exact_solution(run, s).stress(run.reference[chosen])[:, run.axis, run.axis]
    error = np.abs(run.stress[chosen][:, run.axis, run.axis] - exact) / s
    return {"particles": int(chosen.sum()), "axial_max": float(error.max()) if error.size else None,
            "axial_rms": float(np.sqrt(np.mean(error**2))) if error.size else None}


def measure_case(case_dir: Path) -> dict:
    """One summary row: the stress errors per unit S (from run.json's "verification" for the
    exact boundary, from the final frame for the grips), the peaks, the inclusion's strain
    against Eshelby's, relaxation and cost."""
    run = load_sphere_run(case_dir)
    record, s = run.record, remote_stress(run)
    checks = record["verification"] if run.boundary == "exact" else stress_checks(run, s)
    solution = exact_solution(run, s)
    relax = record.get("relaxation") or {}
    row = {"particles": record["derived"]["particles_total"], "radius_voxels": run.radius / run.spacing,
           "remote_stress": s}
    if run.boundary == "grips":
        row["reaction_over_transmitted"] = record["response"]["final_stress"] / s
        row["plane_load_spread"] = transmitted_stress(run)[1]
    for where in ("equator", "outside"):
        for key in ("particles", "axial_max", "axial_rms", "tensor_max", "tensor_rms", "exact_axial_max",
                    "sph_axial_max"):
            row[f"{where}_{key}"] = (checks[where] or {}).get(key)
    row["equator_rho_min"], row["equator_rho_max"] = _compared_range(run)
    row["band_sph_peak"], row["band_exact_peak"] = _band_peak(run, s)
    row["exact_peak"] = solution.stress_concentration().stress
    for key in ("particles", "volumetric_error", "deviatoric_error", "axial_spread", "exact_axial", "sph_axial"):
        row[f"inclusion_{key}"] = (checks.get("inclusion") or {}).get(key)
    row.update(converged=float(bool(relax.get("converged"))), kinetic_over_elastic=relax.get("kinetic_over_elastic"),
               force_residual=relax.get("force_residual"), steps=record["derived"]["steps"]
               if relax.get("converged_at_step") is None else relax["converged_at_step"],
               damaged=float(record["response"]["final_damaged_volume_fraction"] > 0),
               wall_time_s=record["total_wall_time_s"])
    return row


SUMMARY_TEXT = ("case", "boundary", "group", "status")


def summarise(cases: list[Case], directory: Path) -> list[dict]:
    """summary.csv of a sphere study: one row per case, its labels then every measure (%.6g)."""
    rows = []
    for case in cases:
        record = json.loads((directory / case.name / "run.json").read_text())
        rows.append({"case": case.name, **case.labels, "status": record["status"],
                     **measure_case(directory / case.name)})
    numeric = []
    for row in rows:
        numeric += [k for k in row if k not in SUMMARY_TEXT and k not in numeric]

    def cell(value):
        return "nan" if value is None else f"{float(value):.6g}"

    lines = [",".join(["case", "boundary", "status"] + numeric)]
    lines += [",".join([row["case"], row["boundary"], row["status"]] + [cell(row.get(k)) for k in numeric])
              for row in rows]
    tmp = directory / "summary.csv.tmp"
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    os.replace(tmp, directory / "summary.csv")
    return rows


# ---- figures ------------------------------------------------------------------------------------

def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _binned(rho: np.ndarray, values: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Means of values in bins of rho of the given width (one spacing over a), empty bins left out."""
    k = np.floor(rho / width).astype(np.int64)
    counts = np.bincount(k)
    sums = np.bincount(k, weights=values)
    keep = counts > 0
    return (np.flatnonzero(keep) + 0.5) * width, sums[keep] / counts[keep]


def _shade(ax, run: SphereRun, colour: str, label: str | None, inclusion: bool = False) -> None:
    """The region within one support of the sphere's surface (both sides of an inclusion's), and
    the region a support from the held layers may reach, in the case's colour."""
    s = run.support / run.radius
    ax.axvspan(1.0 - s if inclusion else 1.0, 1.0 + s, color=colour, alpha=0.13, lw=0,
               label=f"within a support of the surface ({label})" if label else None)
    ax.axvspan((run.half_edge - run.shell - run.support) / run.radius, run.half_edge / run.radius, color=colour,
               alpha=0.06, lw=0, hatch="//")


def _scatter_profile(ax, run: SphereRun, band: np.ndarray, values: np.ndarray, colour: str, label: str,
                     marker: str = "o") -> None:
    rho = run.rho()[band]
    ax.plot(rho, values, marker, ms=2.0, color=colour, alpha=0.35, lw=0)
    centres, means = _binned(rho, values, run.spacing / run.radius)
    ax.plot(centres, means, "-", marker=marker, ms=3.5, color=colour, lw=1.2, label=label)


def _lateral(run: SphereRun, tensor: np.ndarray) -> np.ndarray:
    """Mean of the two normal components across the axis (the hoop stress on the axis)."""
    b, c = (run.axis + 1) % 3, (run.axis + 2) % 3
    return 0.5 * (tensor[:, b, b] + tensor[:, c, c])


def _radial(run: SphereRun, band: np.ndarray, tensor: np.ndarray) -> np.ndarray:
    """n . T . n with n the in-plane unit vector from the axis to each particle (the equator's radial)."""
    n = run.reference[band].copy()
    n[:, run.axis] = 0.0
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.einsum("ia,iab,ib->i", n, tensor, n)


def _stress_panels(ax_eq, ax_ax, members: list[tuple[str, SphereRun]], half_width: float) -> None:
    """(equator) sigma_aa / S against rho; (axis) sigma_aa / S and the lateral (hoop) stress / S,
    each case's particles and one-spacing bin means against the exact profiles (docs/theory_specimens.md, 'Closed forms:
    the spherical pore')."""
    rho = np.linspace(1.0, half_width, 400)
    for k, (label, run) in enumerate(members):
        colour, s, a = f"C{k}", remote_stress(run), run.axis
        eq, ax_band = run.equator_band(), run.axis_band()
        _scatter_profile(ax_eq, run, eq, run.stress[eq][:, a, a] / s, colour, label)
        _scatter_profile(ax_ax, run, ax_band, run.stress[ax_band][:, a, a] / s, colour, f"{label}: axial")
        _scatter_profile(ax_ax, run, ax_band, _lateral(run, run.stress[ax_band]) / s, colour, f"{label}: hoop",
                         marker="s")
        for ax in (ax_eq, ax_ax):
            _shade(ax, run, colour, label if ax is ax_eq else None)
    exact = exact_solution(members[0][1], 1.0)
    ax_eq.plot(rho, exact.equator_profile(rho)["axial"], "k-", lw=1.6, label="exact (docs/theory_specimens.md, 'Closed "
                                                                             "forms: the spherical pore')")
    axis_exact = exact.axis_profile(rho)
    ax_ax.plot(rho, axis_exact["axial"], "k-", lw=1.6, label="exact axial")
    ax_ax.plot(rho, axis_exact["lateral"], "k--", lw=1.6, label="exact hoop")
    ax_eq.set(xlabel="rho = R / a", ylabel="sigma_aa / S", xlim=(0.9, half_width),
              title="(a) equatorial plane (|x_a| < dx): axial stress")
    ax_ax.set(xlabel="rho = R / a", ylabel="stress / S", xlim=(0.9, half_width),
              title="(b) loading axis (distance < dx): axial and hoop stress")
    for ax in (ax_eq, ax_ax):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)


SHADE_NOTE = ("shaded, per case: within one support of the surface (solid), and the outer layers the measures leave "
              "out (hatched: the held layers' thickness plus a support from a face); dots: particles, lines: means "
              "over one-spacing bins of rho; a: the volume-equivalent radius")


def _wrapped(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


def cavity_profile_figure(members: list[tuple[str, SphereRun]], title: str, path: Path, half_width: float,
                          extra=None) -> Path:
    from warpsph.studies.plotting import save_figure
    from warpsph.studies.study_figures import STUDY_DPI

    plt = _pyplot()
    fig, axes = plt.subplots(1, 3 if extra else 2, figsize=(15 if extra else 12, 5), constrained_layout=True)
    _stress_panels(axes[0], axes[1], members, half_width)
    if extra:
        extra(axes[2])
    fig.suptitle(f"{title}\n{_wrapped(SHADE_NOTE, 210 if extra else 165)}", fontsize=9)
    save_figure(fig, path, dpi=STUDY_DPI)
    return path


ERROR_LINES = (("equator_axial_max", "equator: max |error| of sigma_aa", "-", "o"),
               ("equator_axial_rms", "equator: RMS error of sigma_aa", "--", "s"),
               ("outside_tensor_rms", "outside: RMS error of the tensor", ":", "^"))
COMMON_LINE = ("common_axial_max", "equator: max |error| on the coarsest case's rho range", "-.", "D")


def convergence_figure(rows: list[dict], path: Path) -> Path:
    """Error per unit S against the pore's radius in voxels, per nu (exact boundary)."""
    from warpsph.studies.plotting import save_figure
    from warpsph.studies.study_figures import STUDY_DPI

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    for k, nu in enumerate(sorted({r["nu"] for r in rows})):
        mine = sorted((r for r in rows if r["nu"] == nu), key=lambda r: r["a"])
        for key, label, ls, marker in ERROR_LINES + ((COMMON_LINE,) if "common_axial_max" in mine[0] else ()):
            ax.plot([r["a"] for r in mine], [r[key] for r in mine], ls, marker=marker, color=f"C{k}",
                    label=f"nu = {nu:g}, {label}")
    ax.axhline(0.05, color="tab:red", lw=0.8, label="5% of S")
    ax.set(xscale="log", yscale="log", xlabel="pore radius a [voxels]", ylabel="error / S",
           title="cavity, exact far field: error against resolution")
    from matplotlib.ticker import NullFormatter

    ax.set_xticks(sorted({r["a"] for r in rows}), [str(a) for a in sorted({r["a"] for r in rows})])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    save_figure(fig, path, dpi=STUDY_DPI)
    return path


def _grip_errors(rows: list[dict], reference: dict | None):
    """Panel (c) of the grips figure: the errors against the box half-width."""
    def draw(ax):
        w = [r["half_width"] for r in rows]
        for k, (key, label, ls, marker) in enumerate(ERROR_LINES):
            ax.plot(w, [r[key] for r in rows], ls, marker=marker, color=f"C{k}", label=f"grips, {label}")
            if reference is not None:
                ax.axhline(reference[key], color=f"C{k}", ls=ls, lw=0.8, alpha=0.6,
                           label=f"exact far field, half-width {reference['half_width']:g} a "
                                 "(thin)" if k == 0 else None)
        ax.set(yscale="log", xlabel="box half-width / a", ylabel="error / S",
               title="(c) error against the box size (a = 4 voxels)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    return draw


def strain_figure(groups: dict[str, list[tuple[str, SphereRun]]], path: Path) -> Path:
    """The inclusion study: strain / (S/E_m) inside and outside, along the equator (axial and
    radial) and the axis (axial and lateral), against the exact field (docs/theory_specimens.md, 'Closed forms: one
    ansatz for the pore and the bonded spheres'; docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere')."""
    from warpsph.studies.plotting import save_figure
    from warpsph.studies.study_figures import STUDY_DPI

    plt = _pyplot()
    fig, axes = plt.subplots(len(groups), 2, figsize=(13, 4.5 * len(groups)), constrained_layout=True, squeeze=False)
    for (group, members), (ax_eq, ax_ax) in zip(groups.items(), axes):
        half_width = members[0][1].half_edge / members[0][1].radius
        for k, (label, run) in enumerate(members):
            colour, a = f"C{k}", run.axis
            unit = remote_stress(run) / run.record["parameters"]["matrix"]["youngs_modulus"]
            eq, ax_band = run.equator_band(), run.axis_band()
            _scatter_profile(ax_eq, run, eq, run.strain[eq][:, a, a] / unit, colour, f"{label}: axial")
            _scatter_profile(ax_eq, run, eq, _radial(run, eq, run.strain[eq]) / unit, colour, f"{label}: radial",
                             marker="s")
            _scatter_profile(ax_ax, run, ax_band, run.strain[ax_band][:, a, a] / unit, colour, f"{label}: axial")
            _scatter_profile(ax_ax, run, ax_band, _lateral(run, run.strain[ax_band]) / unit, colour,
                             f"{label}: lateral", marker="s")
            for ax in (ax_eq, ax_ax):
                _shade(ax, run, colour, label if ax is ax_eq else None, inclusion=True)
        run = members[0][1]
        exact = exact_solution(run, run.record["parameters"]["matrix"]["youngs_modulus"])  # strain per unit S/E
        rho = np.linspace(0.0, half_width, 500)[1:]
        ray = np.zeros((rho.size, 3))
        ray[:, (run.axis + 1) % 3] = rho * run.radius
        on_equator = exact.strain(ray)
        ray = np.zeros((rho.size, 3))
        ray[:, run.axis] = rho * run.radius
        on_axis = exact.strain(ray)
        b = (run.axis + 1) % 3
        ax_eq.plot(rho, on_equator[:, run.axis, run.axis], "k-", lw=1.6, label="exact axial")
        ax_eq.plot(rho, on_equator[:, b, b], "k--", lw=1.6, label="exact radial")
        ax_ax.plot(rho, on_axis[:, run.axis, run.axis], "k-", lw=1.6, label="exact axial")
        ax_ax.plot(rho, on_axis[:, b, b], "k--", lw=1.6, label="exact lateral")
        ax_eq.set(title=f"{group}: equatorial plane (|x_a| < dx)", xlabel="rho = R / a", ylabel="strain / (S / E_m)",
                  xlim=(0.0, half_width))
        ax_ax.set(title=f"{group}: loading axis (distance < dx)", xlabel="rho = R / a", ylabel="strain / (S / E_m)",
                  xlim=(0.0, half_width))
        for ax in (ax_eq, ax_ax):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, ncol=2)
    fig.suptitle("study inclusion: strain inside and outside the sphere against the exact field (Eshelby inside)\n"
                 + _wrapped(SHADE_NOTE.replace("of the surface", "of the interface"), 180), fontsize=9)
    save_figure(fig, path, dpi=STUDY_DPI)
    return path


def sphere_figures(name: str, cases: list[Case], directory: Path) -> list[Path]:
    """Every figure of one sphere study, written into its directory."""
    directory = Path(directory)
    runs = [(case, load_sphere_run(directory / case.name)) for case in cases]
    if name == "inclusion":
        groups: dict[str, list] = {}
        for case, run in runs:
            groups.setdefault(case.labels["group"], []).append((f"a = {case.labels['a']}", run))
        return [strain_figure(groups, directory / "inclusion_strain_profiles.png")]
    figures = []
    exact = [(case, run) for case, run in runs if case.labels["boundary"] == "exact"]
    for nu in sorted({case.labels["nu"] for case, _ in exact}):
        members = [(f"a = {case.labels['a']}", run) for case, run in exact if case.labels["nu"] == nu]
        figures.append(cavity_profile_figure(members, f"study cavity: exact far field on the held layers, nu = {nu:g}, "
                                             f"box half-width {EXACT_HALF_WIDTH:g} a",
                                             directory / f"cavity_nu{nu:g}_profiles.png", EXACT_HALF_WIDTH))
    rows = {case.name: {"case": case.name, **case.labels, **measure_case(directory / case.name)} for case, _ in runs}
    exact_rows = [rows[case.name] for case, _ in exact]
    for nu in {r["nu"] for r in exact_rows}:  # every resolution on the coarsest one's compared range
        mine = sorted((r for r in exact_rows if r["nu"] == nu), key=lambda r: r["a"])
        for r in mine:
            r["common_axial_max"] = equator_errors_within(directory / r["case"], mine[0]["equator_rho_min"],
                                                          mine[0]["equator_rho_max"])["axial_max"]
    if len({r["a"] for r in exact_rows}) > 1:
        figures.append(convergence_figure(exact_rows, directory / "cavity_convergence.png"))
    grips = [(case, run) for case, run in runs if case.labels["boundary"] == "grips"]
    if grips:
        grip_rows = [rows[case.name] for case, _ in grips]
        a = grips[0][0].labels["a"]
        reference = next((r for r in exact_rows if r["a"] == a and r["nu"] == grip_rows[0]["nu"]), None)
        members = [(f"half-width {case.labels['half_width']:g} a", run) for case, run in grips]
        figures.append(cavity_profile_figure(
            members, f"study cavity: velocity-driven grips, free sides, nu = {grips[0][0].labels['nu']:g}, a = {a} "
            "voxels; S = the load the box carries (mean over its planes)", directory / "cavity_grips_profiles.png",
            max(c.labels["half_width"] for c, _ in grips), extra=_grip_errors(grip_rows, reference)))
    return figures
