"""docs/validation.md: the studies against the paper's claims and the exact solution.

``warpsph report`` reads the finished studies (``warpsph study all``), measures every case with
:mod:`warpsph.core.analysis`, copies the figures next to the report and writes the markdown. The
pass/fail lines are computed here from the runs, never typed in.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np

from warpsph.core.analysis import (PAPER_PEAK_DAMAGE, WIDTH_FRACTION, compare_models, damage_summary, linear_fit, load_run,
                              measure, relative_spread)
from warpsph.io.markdown import table as _table
from warpsph.studies.report_ablation import ablation_section, peak_flag, peaks_cell
from warpsph.studies.report_spheres import has_sphere_studies, spheres_section
from warpsph.studies.study import BAR_STUDIES, study_cases

MESH_TOLERANCE = 0.15
"""The bound of the mesh-study verdict: widths at fixed h within 15% of their mean."""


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


def _width_spreads(qs, suffix: str = "") -> tuple[float, float]:
    """Spread over N of both width measures (the mesh-independence check), at the end time or,
    with suffix '_at_0.28', when the centre's D first reached 0.28."""
    return (relative_spread([q[f"width_half_peak{suffix}"] for q in qs]),
            relative_spread([q[f"width_above_1e-3{suffix}"] for q in qs]))


def _profile_images(studies: Path, name: str, figdir: str, target: Path) -> list[str]:
    """Copy a study's figures beside the report and embed its profile figures."""
    lines, others = [], []
    for png in _figures(studies, name, target):
        if png.endswith("_profiles.png"):
            lines += [f"![{png}]({figdir}/{png})", ""]
        else:
            others.append(png)
    if others:  # every figure a study makes is reachable from the report
        lines += ["Other figures (energy balances normalised by the work of the ends): "
                  + ", ".join(f"[{n}]({figdir}/{n})" for n in others), ""]
    return lines


def _run_device(studies: Path, name: str, case=None) -> str:
    """Where a study ran: device, its name, Warp, and the commits of warpsph its cases ran."""
    records = [json.loads(p.read_text()) for p in sorted((studies / name).glob("*/run.json"))]
    record = records[0] if case is None else json.loads((studies / name / case.name / "run.json").read_text())
    device = record["host_cpu"] if record["device"] == "cpu" else record["device_name"]
    commits = sorted({(r.get("source_commit") or "an installed copy")[:7] + ("+dirty" if (r.get("source_commit") or "")
                                                                             .endswith("+dirty") else "")
                      for r in records})
    return f"{record['device']} ({device}), Warp {record['warp_version']}, warpsph commit {', '.join(commits)}"


def _case_rows(measured) -> list[list[str]]:
    rows = []
    for case, run, q in measured:
        spacing = run.derived["spacing"]
        rows.append([case.name, str(case.labels["N"]), f"{run.derived['support_radius'] * 1e3:g}",
                     f"{run.derived['support_over_spacing']:.3g}", _num(q["peak_damage"]),
                     _num(q["centre_final_damage"], 3), peaks_cell(q["peak_count"], q["largest_peak_x"], spacing),
                     _mm(q["width_half_peak"]), _mm(q["width_above_1e-3"]), _us(q["centre_time_to_0.28"]),
                     _mm(q["width_half_peak_at_0.28"]), _mm(q["width_above_1e-3_at_0.28"]),
                     peaks_cell(q["peak_count_at_0.28"], q["largest_peak_x_at_0.28"], spacing)
                     if q["peak_count_at_0.28"] is not None else "n/a",
                     _num(q["softening_deviation"], 2), _num(q["inner_velocity_error"], 2),
                     _num(q["inner_stress_error"], 2), _num(q["outer_stress_error"], 2),
                     _num(q["strain_integral_ratio"], 3), _num(q["dissipated_fraction"], 2)])
    return rows


CASE_HEADER = ["case", "N", "support [mm]", "support/dx", "peak D", "centre D", "peaks: count at largest x [mm]",
               f"width D > {WIDTH_FRACTION} peak [mm]", "width D > 1e-3 [mm]", "t(D_c = 0.28) [us]",
               f"at 0.28: width D > {WIDTH_FRACTION} peak [mm]", "at 0.28: width D > 1e-3 [mm]", "at 0.28: peaks",
               "softening dev. / E0 eps_t0", "inner speed err. / v", "inner stress err. / sigma0",
               "outer stress err. / sigma0", "sum eps dx / 2vt", "dissipated / work"]
MOMENT_KEYS = (("end time", ""), ("centre D = 0.28", "_at_0.28"))
"""The two moments every width is read at: the end, and when the centre's D first reaches 0.28."""


def flagged_cases(measured) -> list[str]:
    """Cases whose profile the widths would hide: more than one peak, or the largest more than one
    spacing off centre, at either moment (report_ablation.peak_flag)."""
    out = []
    for case, run, q in measured:
        for label, suffix in MOMENT_KEYS:
            count, x = q[f"peak_count{suffix}"], q[f"largest_peak_x{suffix}"]
            if suffix and count is None:
                continue
            if peak_flag(count, x, run.derived["spacing"]):
                where = "n/a" if x is None else f"{x * 1e3:+.1f} mm"
                out.append(f"{case.name} at the {label}: {count} peak(s), the largest at {where} "
                           f"(spacing {run.derived['spacing'] * 1e3:.2f} mm), centre D {q['centre_final_damage']:.3f}"
                           if not suffix else f"{case.name} at the {label}: {count} peak(s), the largest at {where}")
    return out


def _flag_lines(measured) -> list[str]:
    flags = flagged_cases(measured)
    if not flags:
        return ["Every case has one damage peak, within a spacing of the centre, at both moments.", ""]
    return ["**Flagged** (more than one damage peak, or the largest more than one spacing off centre): "
            + "; ".join(flags) + ".", ""]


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
        for moment, suffix in MOMENT_KEYS:
            s_half, s_low = _width_spreads(qs, suffix)
            control = group.startswith("control")
            ok = (s_half <= MESH_TOLERANCE and s_low <= MESH_TOLERANCE) if not control else \
                (s_half > MESH_TOLERANCE or s_low > MESH_TOLERANCE)
            claim = "widths differ by more than 15% from their mean" if control else "widths within 15% of their mean"
            checks.append([group, moment, f"{s_half:.1%}", f"{s_low:.1%}", claim, _verdict(ok)])
    lines += _flag_lines(measured)
    lines += ["Spread of the widths over N (largest |w - mean| / mean), at the end time and at the paper's moment of "
              "comparison, when the centre's D first reaches 0.28:", ""]
    lines += _table(["group", "moment", f"D > {WIDTH_FRACTION} peak", "D > 1e-3", "claim", "verdict"], checks) + [""]
    lines += _profile_images(studies, "mesh", figdir, target)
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
        for moment, suffix in MOMENT_KEYS:
            for key, label in (("width_half_peak", f"D > {WIDTH_FRACTION} peak"), ("width_above_1e-3", "D > 1e-3")):
                widths = [q[key + suffix] for _, q in qs]
                monotonic = bool(np.all(np.diff(widths) > 0))
                a, b = linear_fit(support, widths) if np.all(np.isfinite(widths)) else (np.nan, np.nan)
                rows.append([f"support = {convention}", moment, label, ", ".join(_mm(w) for w in widths),
                             f"{a * 1e3:.2f} mm + {b:.2f} x support", _verdict(monotonic)])
    lines += _flag_lines(measured)
    lines += ["Widths against the support radius s (fit width = a + b s, least squares), at both moments; the claim: "
              "the width grows monotonically with h:", ""]
    lines += _table(["convention", "moment", "measure", "widths [mm]", "fit", "monotonic growth"], rows) + [""]
    lines += _profile_images(studies, "h", figdir, target)
    return lines


def _model2_moment(run) -> str:
    """The moment model 2's run recorded for model 1's D = 0.28: 'at_damage' (the D of equal
    stiffness, warpsph.studies.study), or 'at_time' in studies written before it (model 1's time)."""
    return "at_damage" if "at_damage" in run.moments else "at_time"


def _models_section(studies: Path, figdir: str, target: Path) -> list[str]:
    """Fig. 6. Both models' stresses are equal by construction (their E(D(eps)) is one function,
    docs/theory.md, 'The damage law and its closed forms'), so what the comparison can test is what differs: model
    2's damage, read at the
    moment model 1's centre reaches 0.28 (model 2's run records its profile at the D of equal
    stiffness, --profile-at-damage)."""
    size = _size(studies, "models")
    cases = study_cases("models", size)
    measured = _measured(studies, "models", cases)
    runs = {case.name: run for case, run, _ in measured}
    bars = sorted({c.labels["N"] for c in cases})
    lines = ["## Damage models (the paper's Fig. 6): `warpsph study models`", "",
             "Models 1 (eq. 12a) and 2 (eq. 12b), h = "
             f"{measured[0][1].parameters['numerics']['smoothing_length'] * 1e3:g} mm, "
             f"N = {', '.join(str(n) for n in bars)}, at the end time and at the time model 1's centre damage first "
             f"reaches the paper's {PAPER_PEAK_DAMAGE} (model 2's run records its profile at that time). "
             f"Run on {_run_device(studies, 'models', measured[0][0])}.", "",
             "**Equal by construction.** The two models give the same stress for the same averaged strain: their "
             "closed forms make E(D(eps))/E0 one function (docs/theory.md, 'The damage law and its closed forms'; "
             "the paper says as much under its Fig. 3), and "
             "the stabilisation is scaled by that stiffness. Every check of stresses, displacements or softening "
             "curves between the two models therefore passes by algebra whatever the solver does; they are listed "
             "below only as a consistency check. What the models decide differently is D itself.", ""]
    lines += _table(CASE_HEADER, _case_rows(measured)) + [""]
    rows, peaks2 = [], []
    for n in bars:
        one, two = runs[f"N{n}_model1"], runs[f"N{n}_model2"]
        end = compare_models(one, two)
        at = None
        moment = _model2_moment(two)
        if "at_0.28" in one.moments and moment in two.moments:
            at = compare_models(replace(one, profile=one.moments["at_0.28"]), replace(two, profile=two.moments[moment]))
            peaks2.append(at["peak_model2"])
        widths_at = "n/a"
        if at is not None:
            w1 = damage_summary(one.moments["at_0.28"]["x"], one.moments["at_0.28"]["damage"])["width_half_peak"]
            w2 = damage_summary(two.moments[moment]["x"], two.moments[moment]["damage"])["width_half_peak"]
            widths_at = f"{_mm(w1)} / {_mm(w2)}"
        rows.append([str(n), _num(end["centre_stress_gap"], 2), _num(end["outside_stress_gap"], 2),
                     "n/a" if at is None else f"{at['peak_model1']:.4f} / {at['peak_model2']:.4f}",
                     "n/a" if at is None else f"{at['stations_where_model2_not_lower']} of "
                                              f"{at['partially_damaged_stations']}",
                     widths_at, f"{_mm(end['width_above_half_model1'])} / {_mm(end['width_above_half_model2'])}"])
    lines += _table(["N", "centre stress gap / E0 eps_t0 (by construction)", "P gap outside / sigma0 (by construction)",
                     "peak D model 1 / 2 at t(0.28)", "stations with D2 >= D1 (of 0 < D1 < 1) at t(0.28)",
                     f"width D > {WIDTH_FRACTION} peak at t(0.28), model 1 / 2 [mm]",
                     "width D > 0.5 at the end, model 1 / 2 [mm]"], rows) + [""]
    if len(peaks2) == len(bars) and len(bars) >= 3:
        lines += [_model2_convergence(bars, peaks2, measured[0][1].material), ""]
    lines += _flag_lines(measured)
    lines += _profile_images(studies, "models", figdir, target)
    return lines


MODEL2_CONSTANT = 1.0e-3
"""Model 2's peak D at model 1's t(0.28) counts as the same at every N within this [-]."""


def _model2_convergence(bars, peaks2, material: dict) -> str:
    """The paper's sentence on model 2's peak (it "stays monotonous and converges with increasing
    particle density"), measured. While both models' largest D sits at the centre, model 2's peak
    at model 1's t(0.28) is eq. (12b) at the strain where eq. (12a) gives 0.28, whatever N."""
    eps_t0, eps_tu = material["initial_failure_strain"], material["critical_failure_strain"]
    eps = 1.0 / (1.0 / eps_t0 + PAPER_PEAK_DAMAGE * (1.0 / eps_tu - 1.0 / eps_t0))
    algebra = (eps - eps_t0) / (eps_tu - eps_t0)
    steps = np.diff(peaks2)
    text = (f"The paper: model 2's peak \"stays monotonous and converges with increasing particle density\". "
            f"Model 2's peak D at model 1's t(0.28): {', '.join(f'{p:.4f}' for p in peaks2)} for N = "
            f"{', '.join(map(str, bars))}; eq. (12b) at the strain where eq. (12a) gives {PAPER_PEAK_DAMAGE} is "
            f"{algebra:.4f}. ")
    if np.all(np.abs(steps) < MODEL2_CONSTANT):
        return text + (f"The peak is the same at every N within {MODEL2_CONSTANT:g}: converged already at the coarsest "
                       "bar, and by algebra, since both peaks sit at the centre, where model 1's D is the 0.28 that "
                       "defines the moment; a monotonic approach is not observable. Converges: **holds** (trivially).")
    monotonic = bool(np.all(steps > 0) or np.all(steps < 0))
    converging = bool(np.all(np.abs(steps[1:]) < np.abs(steps[:-1])))
    return text + (f"Monotonic in N: {_verdict(monotonic)}; successive changes "
                   f"{', '.join(f'{d:+.4f}' for d in steps)}, shrinking: {_verdict(converging)}.")


def _formulations_section(studies: Path, figdir: str, target: Path) -> list[str]:
    """Fig. 4's two columns: the mesh study in TLSPH beside the paper's ULSPH, if it was run."""
    from warpsph.studies.study_figures import COLOURS, formulation_columns_figure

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
                     _mm(q_u["width_half_peak_at_0.28"]), _mm(q_t["width_half_peak_at_0.28"]),
                     _us(q_u["centre_time_to_0.28"]), _us(q_t["centre_time_to_0.28"]),
                     _num(q_u["softening_deviation"], 2), _num(q_t["softening_deviation"], 2)])
    lines += _table(["case", "peak D UL", "peak D TL", "w(D > 0.5 peak) UL [mm]", "w TL [mm]", "w(D > 1e-3) UL [mm]",
                     "w TL [mm]", "at 0.28: w(D > 0.5 peak) UL [mm]", "w TL [mm]", "t(0.28) UL [us]", "t TL [us]",
                     "softening dev. UL", "TL"], rows) + [""]
    lines += _flag_lines(tl)
    for group in ("fixed h, support h", "fixed h, support 2h"):
        qs = [q for case, _, q in tl if case.labels["group"] == group]
        for moment, suffix in MOMENT_KEYS:
            s_half, s_low = _width_spreads(qs, suffix)
            checks.append([f"TLSPH, {group}", moment, f"{s_half:.1%}", f"{s_low:.1%}",
                           _verdict(s_half <= MESH_TOLERANCE and s_low <= MESH_TOLERANCE)])
    lines += ["Mesh independence in TLSPH (spread of the widths over N, the 15% claim), at both moments:", ""]
    lines += _table(["group", "moment", "D > 0.5 peak", "D > 1e-3", "within 15%"], checks) + [""]
    target.mkdir(parents=True, exist_ok=True)
    for convention in ("h", "2h"):
        columns = []
        for heading, measured in (("TLSPH", tl), ("ULSPH (the paper)", ul)):
            members = [(case, run) for case, run, _ in measured if case.labels["group"] == "fixed h, support "
                                                                                           f"{convention}"]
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
            f"N = {run.parameters['particles']} at v = {run.velocity:g} m/s: peak damage {q['peak_damage']:g}; "
            "centre strain at the end "
            f"{centre:.4g} against 2v/c = {2 * eps0:.4g} ({centre / (2 * eps0) - 1:+.2%}); the largest error of the "
            f"doubled plateau (|x| < L/2, clear of the front) is {q['inner_strain_error']:.2%} of v/c, of the single "
            f"wave beyond it {q['outer_strain_error']:.2%}. No damage, centre strain 2v/c within 5%: {_verdict(ok)}.",
            ""]


def write_report(studies: Path, output: Path) -> Path:
    studies, output = Path(studies), Path(output)
    missing = [n for n in BAR_STUDIES if not (studies / n / "study.json").is_file()]
    if missing:
        raise FileNotFoundError(f"no finished study {missing[0]!r} under {studies}: run 'warpsph study all' first")
    target = output.parent / "validation"
    figdir = target.name
    lines = ["# Validation of warpsph against the paper and the exact solution", "",
             "Generated by `warpsph report` from the runs of `warpsph study all`; every number below is measured "
             "from those runs by `warpsph/core/analysis.py`. Definitions: the width of the damaged zone is the "
             "length of "
             f"bar where the cross-section mean of D exceeds {WIDTH_FRACTION} of its peak (also: exceeds 1e-3), with D "
             "linear between stations; the softening deviation is the largest |P - bilinear(eps)| of the centre "
             "station "
             "on the loading softening branch, relative to E0 eps_t0; the exact-solution errors (docs/theory_bar_problem.md, "
             "'The 1D bar and its exact solution') are the "
             "largest errors at the end time (1.5 L/c) 20 mm clear of a wave front and 3 supports clear of the grip "
             "and of the damaged zone: 'inner' is the unloaded zone inside |x| < L/2 (stress 0 and speed 2v for a "
             "broken bar), 'outer' the single-wave zone beyond (stress sigma0 = rho c v, speed v); sum eps dx / 2vt "
             "compares the strain field's elongation with the ends' separation; dissipated / work is "
             "1 - (kinetic + elastic) / (work done by the ends).", ""]
    lines += _mesh_section(studies, figdir, target)
    lines += _h_section(studies, figdir, target)
    lines += _models_section(studies, figdir, target)
    lines += _table1_section(studies)
    if (studies / "ablation" / "study.json").is_file():
        lines += ablation_section(studies, _run_device(studies, "ablation"), _figures(studies, "ablation", target),
                                  figdir)
    lines += _formulations_section(studies, figdir, target)
    if has_sphere_studies(studies):  # absent: the bar studies' report as it was
        lines += spheres_section(studies, figdir, target)
    notes = output.parent / "validation_notes.md"  # the hand-written comparison with the paper
    if notes.is_file():
        lines += [notes.read_text().strip(), ""]
    pore_scale = output.parent / "validation_microstructure.md"  # hand-written from its committed results
    if pore_scale.is_file():
        lines += [pore_scale.read_text().strip(), ""]
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return output
