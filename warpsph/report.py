"""docs/validation.md: the studies against the paper's claims and the exact solution.

``warpsph report`` reads the finished studies (``warpsph study all``), measures every case with
:mod:`warpsph.analysis`, copies the figures next to the report and writes the markdown. The
pass/fail lines are computed here from the runs, never typed in.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from warpsph.analysis import (PAPER_PEAK_DAMAGE, WIDTH_FRACTION, compare_models, linear_fit, load_run, measure,
                              relative_spread)
from warpsph.study import STUDIES, study_cases, time_matched_cases

MESH_TOLERANCE = 0.15
"""The issue's bound: widths at fixed h within 15% of their mean."""


def _mm(value) -> str:
    return "n/a" if value is None or (isinstance(value, float) and np.isnan(value)) else f"{value * 1e3:.2f}"


def _num(value, digits=3) -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "n/a"
    return f"{value:.{digits}g}"


def _us(value) -> str:
    return "never" if value is None else f"{value * 1e6:.2f}"


def _verdict(ok: bool) -> str:
    return "**holds**" if ok else "**does not hold**"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"] + [
        "| " + " | ".join(row) + " |" for row in rows]


def _size(studies: Path, name: str) -> str:
    return json.loads((studies / name / "study.json").read_text())["size"]


def _measured(studies: Path, name: str, cases) -> list[tuple]:
    out = []
    for case in cases:
        run = load_run(studies / name / case.name)
        out.append((case, run, measure(run)))
    return out


def _figures(studies: Path, name: str, target: Path) -> list[str]:
    target.mkdir(parents=True, exist_ok=True)
    names = []
    for png in sorted((studies / name).glob("*.png")):
        shutil.copyfile(png, target / png.name)
        names.append(png.name)
    return names


def _width_spreads(qs) -> tuple[float, float]:
    """Spread over N of both width measures (the mesh-independence check)."""
    return (relative_spread([q["width_half_peak"] for q in qs]), relative_spread([q["width_above_1e-3"] for q in qs]))


def _profile_images(studies: Path, name: str, figdir: str, target: Path) -> list[str]:
    """Copy a study's figures beside the report and embed its profile figures."""
    lines = []
    for png in _figures(studies, name, target):
        if png.endswith("_profiles.png"):
            lines += [f"![{png}]({figdir}/{png})", ""]
    return lines


def _run_device(studies: Path, name: str, case) -> str:
    record = json.loads((studies / name / case.name / "run.json").read_text())
    name = record["host_cpu"] if record["device"] == "cpu" else record["device_name"]
    return f"{record['device']} ({name}), Warp {record['warp_version']}"


def _case_rows(measured) -> list[list[str]]:
    rows = []
    for case, run, q in measured:
        rows.append([case.name, str(case.labels["N"]), f"{run.derived['support_radius'] * 1e3:g}",
                     f"{run.derived['support_over_spacing']:.3g}", _num(q["peak_damage"]),
                     _mm(q["width_half_peak"]), _mm(q["width_above_1e-3"]), _us(q["centre_time_to_0.28"]),
                     _num(q["softening_deviation"], 2), _num(q["inner_velocity_error"], 2),
                     _num(q["outer_stress_error"], 2), _num(q["strain_integral_ratio"], 3),
                     _num(q["dissipated_fraction"], 2)])
    return rows


CASE_HEADER = ["case", "N", "support [mm]", "support/dx", "peak D", f"width D > {WIDTH_FRACTION} peak [mm]",
               "width D > 1e-3 [mm]", "t(D_c = 0.28) [us]", "softening dev. / E0 eps_t0",
               "inner speed err. / v", "outer stress err. / sigma0", "sum eps dx / 2vt", "dissipated / work"]


def _mesh_section(studies: Path, figdir: str, target: Path) -> list[str]:
    measured = _measured(studies, "mesh", study_cases("mesh", _size(studies, "mesh")))
    first = measured[0][1]
    bars = ", ".join(f"{case.labels['N']} ({run.parameters['layers']} layers)" for case, run, _ in measured[:3])
    control = [run.derived["support_over_spacing"] for case, run, _ in measured if case.name.endswith("fixed-ratio")]
    lines = ["## Mesh study (the paper's Fig. 4): `warpsph study mesh`", "",
             f"Model 1, h = {first.parameters['numerics']['smoothing_length'] * 1e3:g} mm fixed, N = {bars}, in both "
             f"support conventions (support = h, support = 2h); control: support/dx = {control[0]:.4g} fixed for "
             f"every N, so the support shrinks with dx. Run on {_run_device(studies, 'mesh', measured[0][0])}.", ""]
    lines += _table(CASE_HEADER, _case_rows(measured)) + [""]
    groups = {}
    for case, run, q in measured:
        groups.setdefault(case.labels["group"], []).append(q)
    checks = []
    for group, qs in groups.items():
        s_half, s_low = _width_spreads(qs)
        control = group.startswith("control")
        ok = (s_half <= MESH_TOLERANCE and s_low <= MESH_TOLERANCE) if not control else \
            (s_half > MESH_TOLERANCE or s_low > MESH_TOLERANCE)
        claim = "widths differ by more than 15% from their mean" if control else "widths within 15% of their mean"
        checks.append([group, f"{s_half:.1%}", f"{s_low:.1%}", claim, _verdict(ok)])
    lines += ["Spread of the widths over N = 101, 151, 201 (largest |w - mean| / mean):", ""]
    lines += _table(["group", f"D > {WIDTH_FRACTION} peak", "D > 1e-3", "claim", "verdict"], checks) + [""]
    lines += _profile_images(studies, "mesh", figdir, target)
    energy = [p.name for p in sorted(target.glob("mesh_*energy.png"))]
    lines += ["Energy balances: " + ", ".join(f"[{n}]({figdir}/{n})" for n in energy), ""]
    return lines


def _h_section(studies: Path, figdir: str, target: Path) -> list[str]:
    measured = _measured(studies, "h", study_cases("h", _size(studies, "h")))
    first = measured[0][1]
    hs = sorted({case.labels["h"] for case, _, _ in measured})
    lines = ["## Smoothing-length study (the paper's Fig. 5): `warpsph study h`", "",
             f"Model 1, N = {first.parameters['particles']} ({first.parameters['layers']} layers), h = "
             f"{', '.join(f'{h * 1e3:g}' for h in hs)} mm, support = h and support = 2h. "
             f"Run on {_run_device(studies, 'h', measured[0][0])}.", ""]
    lines += _table(CASE_HEADER, _case_rows(measured)) + [""]
    rows = []
    for convention in ("h", "2h"):
        qs = [(run.derived["support_radius"], q) for case, run, q in measured if case.labels["convention"] == convention]
        support = [s for s, _ in qs]
        for key, label in (("width_half_peak", f"D > {WIDTH_FRACTION} peak"), ("width_above_1e-3", "D > 1e-3")):
            widths = [q[key] for _, q in qs]
            monotonic = bool(np.all(np.diff(widths) > 0))
            a, b = linear_fit(support, widths)
            rows.append([f"support = {convention}", label, ", ".join(_mm(w) for w in widths),
                         f"{a * 1e3:.2f} mm + {b:.2f} x support", _verdict(monotonic)])
    lines += ["Widths against the support radius s (fit width = a + b s, least squares); the claim: the width grows "
              "monotonically with h:", ""]
    lines += _table(["convention", "measure", "widths [mm]", "fit", "monotonic growth"], rows) + [""]
    lines += _profile_images(studies, "h", figdir, target)
    return lines


def _models_section(studies: Path, figdir: str, target: Path) -> list[str]:
    directory = studies / "models"
    size = _size(studies, "models")
    cases = study_cases("models", size) + time_matched_cases(directory, size)
    measured = _measured(studies, "models", cases)
    runs = {case.name: run for case, run, _ in measured}
    lines = ["## Damage models (the paper's Fig. 6): `warpsph study models`", "",
             f"Models 1 (eq. 12a) and 2 (eq. 12b), h = {measured[0][1].parameters['numerics']['smoothing_length'] * 1e3:g} mm, "
             f"N = {', '.join(str(n) for n in sorted({c.labels['N'] for c in cases}))}, at the end time and at the time "
             f"model 1's centre damage first reaches the paper's {PAPER_PEAK_DAMAGE}. "
             f"Run on {_run_device(studies, 'models', measured[0][0])}.", ""]
    lines += _table(CASE_HEADER, _case_rows(measured)) + [""]
    rows = []
    for n in sorted({case.labels["N"] for case in cases}):
        end = compare_models(runs[f"N{n}_model1"], runs[f"N{n}_model2"])
        soft1 = measure(runs[f"N{n}_model1"])["softening_deviation"]
        soft2 = measure(runs[f"N{n}_model2"])["softening_deviation"]
        at = None
        if f"N{n}_model1_at-0.28" in runs:
            at = compare_models(runs[f"N{n}_model1_at-0.28"], runs[f"N{n}_model2_at-0.28"])
        rows.append([str(n), _num(end["centre_stress_gap"], 2), f"{_num(soft1, 2)} / {_num(soft2, 2)}",
                     _num(end["outside_displacement_gap"], 2), _num(end["outside_stress_gap"], 2),
                     "n/a" if at is None else f"{at['stations_where_model2_not_lower']} of {at['partially_damaged_stations']}",
                     "n/a" if at is None else f"{at['peak_model1']:.3f} / {at['peak_model2']:.3f}",
                     f"{_mm(end['width_above_half_model1'])} / {_mm(end['width_above_half_model2'])}"])
        ok = (end["centre_stress_gap"] <= 0.05 and max(soft1 or 0, soft2 or 0) <= 0.05
              and end["outside_displacement_gap"] <= 0.02 and end["outside_stress_gap"] <= 0.02
              and (at is None or at["stations_where_model2_not_lower"] == 0))
        rows[-1].append(_verdict(ok))
    lines += ["Claims: centre stress-strain curves within 5% of each other and of the bilinear law (relative to "
              "E0 eps_t0); displacement and stress within 2% outside the damaged zone; model 2's D below model 1's "
              "wherever 0 < D1 < 1:", ""]
    lines += _table(["N", "centre stress gap / E0 eps_t0", "softening dev. model 1 / 2", "u gap outside / max u",
                     "P gap outside / sigma0", "stations with D2 >= D1 (of 0 < D1 < 1), at t(0.28)",
                     "peak D, model 1 / 2, at t(0.28)", "width D > 0.5 at the end, model 1 / 2 [mm]", "verdict"],
                    rows) + [""]
    lines += _profile_images(studies, "models", figdir, target)
    return lines


def _formulations_section(studies: Path, figdir: str, target: Path) -> list[str]:
    """Fig. 4's two columns: the mesh study in TLSPH beside the paper's ULSPH, if it was run."""
    from warpsph.study_figures import COLOURS, formulation_columns_figure

    tl_dir = studies / "mesh-tlsph"
    if not (tl_dir / "study.json").is_file():
        return []
    size = json.loads((tl_dir / "study.json").read_text())["size"]
    ul = _measured(studies, "mesh", study_cases("mesh", _size(studies, "mesh")))
    tl = [(case, load_run(tl_dir / case.name), None) for case in study_cases("mesh", size, "tlsph")]
    tl = [(case, run, measure(run)) for case, run, _ in tl]
    lines = ["## Both formulations (the paper's Fig. 4, left and right): `warpsph study mesh --formulation tlsph`",
             "", "The same bars, kernel and damage law in the total-Lagrangian form of the reference study (left "
             "column of the paper's Fig. 4) beside the paper's updated-Lagrangian normalised-corrected SPH (right). "
             f"Run on {_run_device(studies, 'mesh-tlsph', tl[0][0])}.", ""]
    rows, checks = [], []
    for (case_u, run_u, q_u), (case_t, run_t, q_t) in zip(ul, tl):
        rows.append([case_u.name, _num(q_u["peak_damage"]), _num(q_t["peak_damage"]), _mm(q_u["width_half_peak"]),
                     _mm(q_t["width_half_peak"]), _mm(q_u["width_above_1e-3"]), _mm(q_t["width_above_1e-3"]),
                     _us(q_u["centre_time_to_0.28"]), _us(q_t["centre_time_to_0.28"]),
                     _num(q_u["softening_deviation"], 2), _num(q_t["softening_deviation"], 2)])
    lines += _table(["case", "peak D UL", "peak D TL", "w(D > 0.5 peak) UL [mm]", "w TL [mm]", "w(D > 1e-3) UL [mm]",
                     "w TL [mm]", "t(0.28) UL [us]", "t TL [us]", "softening dev. UL", "TL"], rows) + [""]
    for group in ("fixed h, support h", "fixed h, support 2h"):
        qs = [q for case, _, q in tl if case.labels["group"] == group]
        s_half, s_low = _width_spreads(qs)
        checks.append([f"TLSPH, {group}", f"{s_half:.1%}", f"{s_low:.1%}",
                       _verdict(s_half <= MESH_TOLERANCE and s_low <= MESH_TOLERANCE)])
    lines += ["Mesh independence in TLSPH (spread of the widths over N, the 15% claim):", ""]
    lines += _table(["group", "D > 0.5 peak", "D > 1e-3", "within 15%"], checks) + [""]
    target.mkdir(parents=True, exist_ok=True)
    for convention in ("h", "2h"):
        columns = []
        for heading, measured in (("TLSPH", tl), ("ULSPH (the paper)", ul)):
            members = [(case, run) for case, run, _ in measured if case.labels["group"] == f"fixed h, support {convention}"]
            columns.append((heading, [(f"N = {case.labels['N']}", run,
                                       {"color": COLOURS.get(case.labels["N"], f"C{k}"), "lw": 1.3})
                                      for k, (case, run) in enumerate(members)]))
        name = f"fig4_two_columns_support-{convention}.png"
        h = tl[0][1].parameters["numerics"]["smoothing_length"]
        formulation_columns_figure(columns, f"Fig. 4 layout, h = {h * 1e3:g} mm, support = {convention}: TLSPH (left), "
                                   f"ULSPH (right)", target / name)
        lines += [f"![{name}]({figdir}/{name})", ""]
    return lines


def _table1_section(studies: Path) -> list[str]:
    case = study_cases("table1", _size(studies, "table1"))[0]
    run = load_run(studies / "table1" / case.name)
    q = measure(run)
    eps0 = run.velocity / run.wave_speed
    centre = float(run.centre["strain_xx"][-1])
    ok = q["peak_damage"] == 0.0 and abs(centre / (2 * eps0) - 1) <= 0.05
    return ["## Table 1's literal load: `warpsph study table1`", "",
            f"N = {run.parameters['particles']} at v = {run.velocity:g} m/s: peak damage {q['peak_damage']:g}; centre strain at the end "
            f"{centre:.4g} against 2v/c = {2 * eps0:.4g} ({centre / (2 * eps0) - 1:+.2%}); the largest error of the "
            f"doubled plateau (|x| < L/2, clear of the front) is {q['inner_strain_error']:.2%} of v/c, of the single "
            f"wave beyond it {q['outer_strain_error']:.2%}. No damage, centre strain 2v/c within 5%: {_verdict(ok)}.",
            ""]


def write_report(studies: Path, output: Path) -> Path:
    studies, output = Path(studies), Path(output)
    missing = [n for n in STUDIES if not (studies / n / "study.json").is_file()]
    if missing:
        raise FileNotFoundError(f"no finished study {missing[0]!r} under {studies}: run 'warpsph study all' first")
    target = output.parent / "validation"
    figdir = target.name
    lines = ["# Validation of warpsph against the paper and the exact solution", "",
             "Generated by `warpsph report` from the runs of `warpsph study all`; every number below is measured "
             "from those runs by `warpsph/analysis.py`. Definitions: the width of the damaged zone is the length of "
             f"bar where the cross-section mean of D exceeds {WIDTH_FRACTION} of its peak (also: exceeds 1e-3), with D "
             "linear between stations; the softening deviation is the largest |P - bilinear(eps)| of the centre station "
             "on the loading softening branch, relative to E0 eps_t0; the exact-solution errors (BAR.md 6) are the "
             "largest errors at the end time (1.5 L/c) 20 mm clear of a wave front and 3 supports clear of the grip "
             "and of the damaged zone: 'inner' is the unloaded zone inside |x| < L/2 (stress 0 and speed 2v for a "
             "broken bar), 'outer' the single-wave zone beyond (stress sigma0 = rho c v, speed v); sum eps dx / 2vt "
             "compares the strain field's elongation with the ends' separation; dissipated / work is "
             "1 - (kinetic + elastic) / (work done by the ends).", ""]
    lines += _mesh_section(studies, figdir, target)
    lines += _h_section(studies, figdir, target)
    lines += _models_section(studies, figdir, target)
    lines += _table1_section(studies)
    lines += _formulations_section(studies, figdir, target)
    notes = output.parent / "validation_notes.md"  # the hand-written comparison with the paper
    if notes.is_file():
        lines += [notes.read_text().strip(), ""]
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return output
