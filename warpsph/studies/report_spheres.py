"""The sphere studies' section of docs/validation.md (``warpsph study cavity``, ``... inclusion``).

Every number is measured from the runs under the studies' root by
:func:`warpsph.studies.study_spheres.measure_case`; the verdicts are computed here, never typed in.
:func:`write_report` calls :func:`spheres_section` only when one of the two studies exists, so a
report of the bar studies alone is unchanged; :func:`write_spheres_report` writes the section on
its own (docs/validation_spheres.md, ``warpsph report spheres``) where the bar studies' runs are
not at hand.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from warpsph.io.markdown import table as _table
from warpsph.studies.study_spheres import EXACT_HALF_WIDTH, GRIP_END_STRAIN, equator_errors_within, measure_case, sphere_cases

TOLERANCE = 0.05
"""The verification bound: errors per unit S (cavity) and relative strain errors (inclusion) at a = 8."""
FINE_RADIUS = 8
"""The resolution the bound is checked at (the finest the CPU runs)."""


def _num(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "n/a"
    return f"{value:.{digits}g}"


def _pct(value) -> str:
    return "n/a" if value is None or np.isnan(value) else f"{100 * value:.2f}%"


def _signed_pct(value) -> str:
    return "n/a" if value is None or np.isnan(value) else f"{100 * value:+.2f}%"


def _verdict(ok: bool) -> str:
    return "**holds**" if ok else "**does not hold**"


def _measured(studies: Path, name: str) -> tuple[dict, list[dict]]:
    study = json.loads((studies / name / "study.json").read_text())
    rows = [{"case": case.name, **case.labels, **measure_case(studies / name / case.name)}
            for case in sphere_cases(name, study["size"], study.get("formulation", "ulsph"))]
    return study, rows


def _run_device(studies: Path, name: str) -> str:
    records = [json.loads(p.read_text()) for p in sorted((studies / name).glob("*/run.json"))]
    record = records[0]
    device = record["host_cpu"] if record["device"] == "cpu" else record["device_name"]
    commits = sorted({(r.get("source_commit") or "an installed copy")[:7]
                      + ("+dirty" if (r.get("source_commit") or "").endswith("+dirty") else "") for r in records})
    wall = sum(r["total_wall_time_s"] for r in records)
    return (f"{record['device']} ({device}), Warp {record['warp_version']}, warpsph commit {', '.join(commits)}; "
            f"{len(records)} cases, {wall / 60:.1f} min of run time summed over the cases (each its own process, "
            f"as many at once as the CPU has cores)")


def _figures(studies: Path, name: str, figdir: str, target: Path, pattern: str = "*.png") -> list[str]:
    """Copy a study's figures matching pattern beside the report and embed them."""
    target.mkdir(parents=True, exist_ok=True)
    lines = []
    for png in sorted((studies / name).glob(pattern)):
        shutil.copyfile(png, target / png.name)
        lines += [f"![{png.name}]({figdir}/{png.name})", ""]
    return lines


def _relaxed(row: dict) -> str:
    state = "at rest" if row["converged"] else "moving"
    return f"{state}, K/E {_num(row['kinetic_over_elastic'], 2)}"


def _peaks(row: dict) -> str:
    return f"{row['band_sph_peak']:.3f} / {row['band_exact_peak']:.3f} / {row['exact_peak']:.3f}"


def _compared(row: dict) -> str:
    return f"{row['equator_particles']} ({row['equator_rho_min']:.2f}-{row['equator_rho_max']:.2f})"


def _compared_peak(row: dict) -> str:
    return f"{row['equator_sph_axial_max']:.3f} / {row['equator_exact_axial_max']:.3f}"


EXACT_HEADER = ["case", "a [voxels] (equivalent)", "nu", "particles", "equator: compared (rho)", "equator max / S",
                "equator RMS / S", "outside: compared", "outside axial max / S", "outside tensor RMS / S",
                "equator compared: peak sigma_aa/S SPH / "
                "exact", "equator band peak sigma_aa/S: SPH / exact there / K_t",
                "relaxation", "steps", "wall [s]"]


def _exact_row(row: dict) -> list[str]:
    return [row["case"], f"{row['a']} ({row['radius_voxels']:.3f})", f"{row['nu']:g}", str(row["particles"]),
            _compared(row), _pct(row["equator_axial_max"]), _pct(row["equator_axial_rms"]),
            str(row["outside_particles"]), _pct(row["outside_axial_max"]), _pct(row["outside_tensor_rms"]),
            _compared_peak(row), _peaks(row), _relaxed(row), str(row["steps"]), f"{row['wall_time_s']:.0f}"]


CONVERGENCE_KEYS = (("equator_axial_max", "equator max"), ("equator_axial_rms", "equator RMS"),
                    ("outside_tensor_rms", "outside tensor RMS"))


def _common_region(directory: Path, mine: list[dict]) -> list[dict]:
    """The equator's errors of every resolution over the coarsest case's compared rho range."""
    low, high = mine[0]["equator_rho_min"], mine[0]["equator_rho_max"]
    out = []
    for r in mine:
        inside = equator_errors_within(directory / r["case"], low, high)
        out.append({**r, "common_axial_max": inside["axial_max"], "common_axial_rms": inside["axial_rms"]})
    return out


def _cavity_checks(directory: Path, exact: list[dict]) -> list[str]:
    """Per nu: below 5% of S at a = 8, and falling with every step of resolution, over each
    case's compared region and over the coarsest case's."""
    rows = []
    for nu in sorted({r["nu"] for r in exact}):
        mine = _common_region(directory, sorted((r for r in exact if r["nu"] == nu), key=lambda r: r["a"]))
        fine = next((r for r in mine if r["a"] == FINE_RADIUS), None)
        span = f"rho {mine[0]['equator_rho_min']:.2f}-{mine[0]['equator_rho_max']:.2f}"
        for key, label in CONVERGENCE_KEYS + (("common_axial_max", f"equator max on {span}"),
                                              ("common_axial_rms", f"equator RMS on {span}")):
            values = [r[key] for r in mine]
            falling = len(values) > 1 and bool(np.all(np.diff(values) < 0))
            rows.append([f"{nu:g}", label, " -> ".join(f"{v:.2%} (a = {r['a']})" for v, r in zip(values, mine)),
                         "n/a" if fine is None else _verdict(fine[key] < TOLERANCE),
                         _verdict(falling) if len(values) > 1 else "n/a (one resolution)"])
    return _table(["nu", "measure", "error / S against a", f"below {TOLERANCE:.0%} of S at a = {FINE_RADIUS}",
                   "falls with resolution"], rows)


def _cavity_lines(studies: Path, figdir: str, target: Path) -> list[str]:
    study, rows = _measured(studies, "cavity")
    exact = [r for r in rows if r["boundary"] == "exact"]
    grips = [r for r in rows if r["boundary"] == "grips"]
    lines = ["### A spherical pore (docs/theory_specimens.md, 'Closed forms: the spherical pore'): `warpsph study "
             "cavity`", "",
             f"Size `{study['size']}`; run on {_run_device(studies, 'cavity')}. Exact far field: box half-width "
             f"{EXACT_HALF_WIDTH:g} a (edge 5 a voxels), the exact displacement held on the outer layers of every "
             "face, "
             f"remote stress S = {exact[0]['remote_stress'] / 1e6:.4g} MPa (the specimen's default, a quarter of the "
             "matrix's E eps_t0: elastic at the pore's 2 S). The compared peak is the largest sigma_aa / S of the "
             "equator's compared particles (run.json's), against the exact field's largest there; the "
             "equator band peak is the largest sigma_aa / S of the particles within one spacing of the equatorial "
             "plane at any R (next to the surface, where the kernel straddles it), the exact field's largest at "
             "the same particles, and the surface value K_t.", ""]
    lines += _table(EXACT_HEADER, [_exact_row(r) for r in exact]) + [""]
    lines += ["The claim checked: at a = 8 the error is below 5% of S, and it falls with resolution (as it "
              "comes out; nothing here is tuned to it). The compared regions differ between resolutions: a "
              "support from the surface and from the held layers leaves a thin shell of the coarse box "
              "(rho in the table), while the fine one is compared closer to the surface, where the field changes "
              "fastest; the last two rows of each nu compare the equator on the coarsest case's region only:", ""]
    lines += _cavity_checks(studies / "cavity", exact) + [""]
    lines += _figures(studies, "cavity", figdir, target, "cavity_nu*.png")
    lines += _figures(studies, "cavity", figdir, target, "cavity_convergence.png")
    if grips:
        lines += _grip_lines(grips, exact) + _figures(studies, "cavity", figdir, target, "cavity_grips*.png")
    return lines


def _grip_lines(grips: list[dict], exact: list[dict]) -> list[str]:
    reference = next((r for r in exact if r["a"] == grips[0]["a"] and r["nu"] == grips[0]["nu"]), None)
    rows = [[r["case"], f"{r['half_width']:g}", str(r["particles"]), f"{r['remote_stress'] / 1e3:.1f}",
             f"{r['reaction_over_transmitted']:.3f}", _pct(r["plane_load_spread"]), _compared(r),
             _pct(r["equator_axial_max"]),
             _pct(r["equator_axial_rms"]), _pct(r["outside_tensor_rms"]), _relaxed(r), str(r["steps"]),
             f"{r['wall_time_s']:.0f}"] for r in grips]
    if reference is not None:
        rows.append([f"{reference['case']} (exact far field)", f"{reference['half_width']:g}",
                     str(reference["particles"]), f"{reference['remote_stress'] / 1e3:.1f}", "n/a", "n/a",
                     _compared(reference),
                     _pct(reference["equator_axial_max"]), _pct(reference["equator_axial_rms"]),
                     _pct(reference["outside_tensor_rms"]), _relaxed(reference), str(reference["steps"]),
                     f"{reference['wall_time_s']:.0f}"])
    widest = max(grips, key=lambda r: r["half_width"])
    return [f"**Velocity-driven grips, free sides** (`--boundary grips --relax --end-strain {GRIP_END_STRAIN:g}`), "
            f"a = {grips[0]['a']} voxels, nu = {grips[0]['nu']:g}: the finite box's error. The grips move until the "
            "end strain is reached and the run ends there, so the relaxation's stop never applies and the body is "
            "still moving (K/E in the table), and the damping, which acts on the absolute velocity, loads the body as "
            "it moves. S is the load the box carries, "
            "the mean over its voxel planes clear of the grips of sum P_aa dx^2 / L^2 (the exact solution with "
            "that S carries the same load); the grips' reaction force over L^2 and the spread of the planes' "
            "loads ((max - min) / mean, zero at rest) are given beside it. The compared regions are those of the "
            "exact boundary (a support clear of the surface, and of the grips' layer thickness plus a support "
            "from every face).", ""] + _table(
        ["case", "half-width / a", "particles", "S [kPa]", "reaction / S", "plane load spread",
         "equator: compared (rho)", "equator max / S",
         "equator RMS / S", "outside tensor RMS / S", "state at the end", "steps", "wall [s]"], rows) + [
        "", f"From half-width {min(r['half_width'] for r in grips):g} a to {widest['half_width']:g} a the equator's "
        f"largest error goes {' -> '.join(_pct(r['equator_axial_max']) for r in grips)} of S and the outside RMS "
        f"{' -> '.join(_pct(r['outside_tensor_rms']) for r in grips)}"
        + ("" if reference is None else f", against {_pct(reference['equator_axial_max'])} and "
           f"{_pct(reference['outside_tensor_rms'])} under the exact far field at half-width "
           f"{reference['half_width']:g} a") + ".", ""]


def _inclusion_lines(studies: Path, figdir: str, target: Path) -> list[str]:
    study, rows = _measured(studies, "inclusion")
    table = [[r["case"], f"{r['contrast']:.3g}", f"{r['a']} ({r['radius_voxels']:.3f})", str(r["particles"]),
              str(r["inclusion_particles"]), _signed_pct(r["inclusion_volumetric_error"]),
              _pct(r["inclusion_deviatoric_error"]), _pct(r["inclusion_axial_spread"]), _pct(r["equator_axial_max"]),
              _pct(r["outside_tensor_rms"]), _relaxed(r), str(r["steps"]), f"{r['wall_time_s']:.0f}"] for r in rows]
    checks = []
    for contrast in sorted({r["contrast"] for r in rows}, reverse=True):
        mine = sorted((r for r in rows if r["contrast"] == contrast), key=lambda r: r["a"])
        fine = next((r for r in mine if r["a"] == FINE_RADIUS), None)
        for key, label in (("inclusion_volumetric_error", "volumetric"), ("inclusion_deviatoric_error", "deviatoric")):
            values = [abs(r[key]) for r in mine]
            checks.append([f"{contrast:.3g}", label, " -> ".join(f"{v:.2%} (a = "
                                                                 f"{r['a']})" for v, r in zip(values, mine)),
                           "n/a" if fine is None else _verdict(abs(fine[key]) < TOLERANCE),
                           "n/a (one resolution)" if len(values) < 2 else ("yes" if np.all(np.diff(values) < 0)
                                                                           else "no")])
    return (["### An elastic sphere (docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere'): `warpsph "
             "study inclusion`", "",
             f"Size `{study['size']}`; run on {_run_device(studies, 'inclusion')}. Matrix E_m = 5 GPa, nu = 0.25 on "
             f"both sides, one density, exact far field at half-width {EXACT_HALF_WIDTH:g} a, S = "
             f"{rows[0]['remote_stress'] / 1e6:.4g} MPa. The inclusion's mean "
             "strain over its particles at R <= a - support against Eshelby's uniform one: the relative error of "
             "the volumetric part (signed) and of the deviatoric part (norm), and the spread of the axial strain "
             "inside (std / mean); the matrix's stress errors as for the pore.", ""]
            + _table(["case", "E_i / E_m", "a [voxels] (equivalent)", "particles", "inside: compared",
                      "volumetric error", "deviatoric error", "axial spread inside", "equator max / S",
                      "outside tensor RMS / S", "relaxation", "steps", "wall [s]"], table) + ["",
             f"Eshelby's factors within {TOLERANCE:.0%} at a = {FINE_RADIUS}:", ""]
            + _table(["E_i / E_m", "part", "absolute error against a", f"below {TOLERANCE:.0%} at a = {FINE_RADIUS}",
                      "falls with resolution"], checks) + [""]
            + _figures(studies, "inclusion", figdir, target))


def has_sphere_studies(studies: Path) -> bool:
    return any((Path(studies) / name / "study.json").is_file() for name in ("cavity", "inclusion"))


def spheres_section(studies: Path, figdir: str, target: Path) -> list[str]:
    """The section's markdown lines, its figures copied into target (linked as figdir/NAME)."""
    studies = Path(studies)
    lines = ["## Spheres in a matrix against the closed form (docs/theory_specimens.md)", "",
             "A voxel box (`warpsph scenario specimen`), one particle per voxel of spacing dx, kernel support "
             "1.9 dx, with a centred pore or inclusion of a voxels' radius; rho = R / a with a the "
             "volume-equivalent radius of the voxels removed or converted (docs/theory_specimens.md, 'Finite boxes and "
             "how to compare with SPH' (item 4)). Under the exact "
             "far field the held layers' displacement rises over two P-wave transits of the box and dynamic "
             "relaxation (mass-proportional damping) runs until the kinetic energy is below 1e-6 of the elastic; "
             "then the stress is compared particle by particle with the exact field of "
             "`warpsph/core/elasticity.py`, per unit of the remote stress S, where no kernel support straddles the "
             "sphere's surface or the held layers (`warpsph/core/verification.py`): 'outside' is every particle at "
             "R >= a + support and deeper than the held layers plus a support from every face, 'equator' those of "
             "them within one spacing of the equatorial plane. Errors are |SPH - exact| / S of sigma_aa (a the "
             "loading axis) and the Frobenius norm of the whole tensor's error over S.", ""]
    if (studies / "cavity" / "study.json").is_file():
        lines += _cavity_lines(studies, figdir, target)
    if (studies / "inclusion" / "study.json").is_file():
        lines += _inclusion_lines(studies, figdir, target)
    return lines


def write_spheres_report(studies: Path, output: Path) -> Path:
    """The section alone, as its own markdown file, its figures beside it in validation/."""
    from warpsph.io.output import write_text

    studies, output = Path(studies), Path(output)
    if not has_sphere_studies(studies):
        raise FileNotFoundError(f"no finished study 'cavity' or 'inclusion' under {studies}: run 'warpsph study "
                                "cavity' first")
    target = output.parent / "validation"
    lines = ["# Validation of warpsph: spheres in a matrix", "",
             "Generated by `warpsph report spheres` from the runs of `warpsph study cavity` and `warpsph study "
             "inclusion`: the section `warpsph report` adds to docs/validation.md when those studies are present.",
             ""] + spheres_section(studies, target.name, target)
    output.parent.mkdir(parents=True, exist_ok=True)
    write_text(output, "\n".join(lines) + "\n")
    return output
