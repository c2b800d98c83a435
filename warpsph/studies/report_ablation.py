"""docs/validation.md's ablation section: which mechanism sets the damaged zone's width.

Each mechanism that scales with the support is switched off or replaced in turn (study.py's
ABLATION_VARIANTS) at fixed h over N = 101, 151, 201, in both support conventions, and the
widths are read at the end time and at the moment the centre's D first reaches 0.28. The rule
that decides, fixed before any case ran:

    a mechanism *sets* the width if switching it off changes the fixed-h widths by more than
    ABLATION_CHANGE (the mean over N of |w / w_default - 1|), or makes their spread over N as
    large as the fixed-h/dx control's (the default's control at the same moment and measure).

A row's verdict is "sets" if either width measure meets the rule at that moment.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warpsph.core.analysis import WIDTH_FRACTION, load_run, measure, relative_spread
from warpsph.io.markdown import table as _table
from warpsph.studies.study import ABLATION_CONTROLS, ABLATION_VARIANTS, study_cases

ABLATION_CHANGE = 0.20
"""The rule's bound on the mean change of the fixed-h widths (20%)."""
MESH_TOLERANCE = 0.15
"""The mesh study's bound: widths at fixed h within 15% of their mean (the paper's claim)."""
MOMENTS = (("end", "end time"), ("at_0.28", "centre D = 0.28"))
MEASURES = (("width_half_peak", f"D > {WIDTH_FRACTION} peak"), ("width_above_1e-3", "D > 1e-3"))
MEANING = {
    "strain": "the default: Shepard average of the equivalent strain",
    "none": "non-local average off: local damage",
    "energy": "eq. (8c) as written: average of the energy release Y (for model 1 the RMS strain)",
    "energy-smooth": "eq. (8c) and eq. (8b): the stress also averaged",
    "no-viscosity": "artificial viscosity off",
    "no-hourglass": "hourglass control off",
    "no-xsph": "XSPH velocity smoothing off",
    "stencil-only": "local damage with viscosity, hourglass control and XSPH all off: only the corrected "
                    "gradient's stencil spans the support",
}


def _mm(value) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value * 1e3:.2f}"


def peak_flag(count, largest_x, spacing: float) -> bool:
    """A profile the tables must not hide: more than one damage peak, or the largest more than one
    spacing off the centre of this symmetric problem."""
    return count is None or count != 1 or largest_x is None or abs(largest_x) > spacing * (1.0 + 1e-6)


def peaks_cell(count, largest_x, spacing: float) -> str:
    """'1 at +0.0 mm', with a flag when peak_flag says so; 'never' for a moment never reached."""
    if count is None:
        return "never"
    where = "n/a" if largest_x is None else f"{round(largest_x * 1e3, 1) + 0.0:+.1f}"
    return f"{count} at {where}" + (" **(flag)**" if peak_flag(count, largest_x, spacing) else "")


def _percent(value: float) -> str:
    """A spread or change; 'n/a' where a case has no zone (never damaged, or never at 0.28)."""
    return f"{value:.1%}" if np.isfinite(value) else "n/a"


def case_widths(directory: Path, case) -> dict:
    """A case's widths at both moments, its peaks and status, from its run directory."""
    record = json.loads((directory / case.name / "run.json").read_text())
    out = {"status": record["status"], "N": case.labels["N"]}
    if record["status"] != "completed":
        failure = record.get("failure", {})
        out["failure"] = f"unstable at step {failure.get('step')} (t = {failure.get('time', float('nan')) * 1e6:.2f} us)"
        return out
    q = measure(load_run(directory / case.name))
    at = record.get("at_0.28") or {}
    out["end"] = {key: q[key] for key, _ in MEASURES}
    out["at_0.28"] = {key: at.get(key, float("nan")) for key, _ in MEASURES}
    out["peaks"] = {"end": (record["damage"].get("peak_count"), record["damage"].get("largest_peak_x")),
                    "at_0.28": (at.get("peak_count"), at.get("largest_peak_x"))}
    out["spacing"] = record["derived"]["spacing"]
    return out


def width_change(widths, default_widths) -> float:
    """The mean over N of |w / w_default - 1| [-]: how much switching a mechanism off moves the widths."""
    return float(np.mean([abs(w / d - 1.0) for w, d in zip(widths, default_widths)]))


def sets_width(widths, default_widths, control_spread: float) -> bool | None:
    """The rule of this module's docstring for one width measure at one moment: the change
    exceeds ABLATION_CHANGE, or the spread over N reaches the fixed-h/dx control's. None (no
    verdict) where a bar has no zone to measure: no damage, or the moment never came."""
    values = np.asarray(list(widths) + list(default_widths), dtype=np.float64)
    if not np.all(np.isfinite(values) & (values > 0.0)) or not np.isfinite(control_spread):
        return None
    return width_change(widths, default_widths) > ABLATION_CHANGE or relative_spread(widths) >= control_spread


def _any(verdicts) -> bool | None:
    """'Sets' if either measure says so; no verdict if neither does and one has none."""
    verdicts = list(verdicts)
    if any(v is True for v in verdicts):
        return True
    return None if any(v is None for v in verdicts) else False


def _spread(rows: list[dict], moment: str, key: str) -> float:
    return relative_spread([r[moment][key] for r in rows])


def ablation_table(studies: Path) -> dict:
    """Every variant's widths, spreads, changes against the default and verdicts, by convention."""
    directory = Path(studies) / "ablation"
    size = json.loads((directory / "study.json").read_text())["size"]
    groups: dict = {}
    for case in study_cases("ablation", size):
        convention = "control" if case.name.split("_")[1] == "fixed-ratio" else case.labels["convention"]
        groups.setdefault((convention, case.labels["variant"]), []).append(case_widths(directory, case))
    result = {}
    for (convention, variant), rows in groups.items():
        entry = {"rows": rows, "stable": all(r["status"] == "completed" for r in rows)}
        if entry["stable"]:
            entry["spread"] = {(m, k): _spread(rows, m, k) for m, _ in MOMENTS for k, _ in MEASURES}
        result[(convention, variant)] = entry
    for (convention, variant), entry in result.items():
        if convention == "control" or not entry["stable"]:
            continue
        entry["mesh_independent"] = {m: all(entry["spread"][(m, k)] <= MESH_TOLERANCE for k, _ in MEASURES)
                                     for m, _ in MOMENTS}
        default, control = result[(convention, "strain")], result[("control", "strain")]
        if not (default["stable"] and control["stable"]):  # nothing to compare with
            entry["change"] = {(m, k): float("nan") for m, _ in MOMENTS for k, _ in MEASURES}
            entry["sets"] = {m: None for m, _ in MOMENTS}
            continue
        widths = {(m, k): ([r[m][k] for r in entry["rows"]], [d[m][k] for d in default["rows"]])
                  for m, _ in MOMENTS for k, _ in MEASURES}
        entry["change"] = {mk: width_change(*pair) for mk, pair in widths.items()}
        entry["sets"] = {m: _any(sets_width(*widths[(m, k)], control["spread"][(m, k)]) for k, _ in MEASURES)
                         for m, _ in MOMENTS}
    return result


def _no_zone(rows: list[dict], moment: str) -> str:
    """Which bars have no zone to measure at a moment (no damage, or the moment never came)."""
    missing = [str(r["N"]) for r in rows if not all(np.isfinite(r[moment][k]) and r[moment][k] > 0 for k, _ in MEASURES)]
    return f"no damaged zone at N = {', '.join(missing)}" if missing else "the default or the control has none"


def _widths_cell(rows: list[dict], moment: str, key: str) -> str:
    return " / ".join(_mm(r[moment][key]) for r in rows)


def ablation_section(studies: Path, run_on: str, figures: list[str] = (), figdir: str = "validation") -> list[str]:
    table = ablation_table(studies)
    bars = sorted({r["N"] for entry in table.values() for r in entry["rows"]})
    lines = ["## What sets the width: `warpsph study ablation`", "",
             f"Model 1, h = 2.5 mm, N = {', '.join(map(str, bars))}, both support conventions; each mechanism that "
             "scales with the support switched off or replaced in turn; widths at the end time and when the centre's "
             f"D first reaches 0.28 (the recorder's profile, interpolated between steps). Run on {run_on}.", "",
             "**The rule, stated before the runs:** a mechanism *sets* the width if switching it off changes the "
             f"fixed-h widths by more than {ABLATION_CHANGE:.0%} (the mean over N of |w / w_default - 1|), or makes "
             "their spread over N as large as the fixed-h/dx control's (the default's, at the same moment and "
             "measure). A row says *sets* if either width measure meets the rule at that moment.", "",
             "Model 1 has beta = 0, so eq. (8c)'s average of Y is the root-mean-square average of the equivalent "
             "strain: `energy` differs from `strain` only by weighting the larger strains more.", ""]
    header = ["variant", "support", "moment", f"widths D > {WIDTH_FRACTION} peak [mm]", "widths D > 1e-3 [mm]",
              "spread over N (0.5 / 1e-3)", "change vs default (0.5 / 1e-3)", "peaks: count at largest x [mm]",
              "verdict"]
    body = []
    for convention in ("h", "2h"):
        for variant in ABLATION_VARIANTS:
            entry = table[(convention, variant)]
            if not entry["stable"]:
                failed = "; ".join(f"N = {r['N']}: {r['failure']}" for r in entry["rows"] if r["status"] != "completed")
                body.append([variant, convention, "-", "-", "-", "-", "-", "-", f"unstable ({failed})"])
                continue
            for moment, label in MOMENTS:
                spread = " / ".join(_percent(entry["spread"][(moment, k)]) for k, _ in MEASURES)
                change = "-" if variant == "strain" else " / ".join(
                    _percent(entry["change"][(moment, k)]) for k, _ in MEASURES)
                peaks = " / ".join(peaks_cell(*r["peaks"][moment], r["spacing"]) for r in entry["rows"])
                verdict = "default" if variant == "strain" else {True: "**sets**", False: "does not set",
                                                                 None: "no verdict: " + _no_zone(entry["rows"], moment)
                                                                 }[entry["sets"][moment]]
                body.append([variant, convention, label, _widths_cell(entry["rows"], moment, "width_half_peak"),
                             _widths_cell(entry["rows"], moment, "width_above_1e-3"), spread, change, peaks, verdict])
    for variant in ABLATION_CONTROLS:
        entry = table[("control", variant)]
        for moment, label in MOMENTS:
            spread = " / ".join(_percent(entry["spread"][(moment, k)]) for k, _ in MEASURES)
            body.append([f"{variant}, control", "support/dx fixed", label,
                         _widths_cell(entry["rows"], moment, "width_half_peak"),
                         _widths_cell(entry["rows"], moment, "width_above_1e-3"), spread, "-", "-", "control"])
    lines += _table(header, body) + [""]
    lines += ["Variants: " + "; ".join(f"`{k}`: {v}" for k, v in MEANING.items()) + ".", ""]
    lines += answer(table)
    embedded = [f for f in figures if f.endswith("_N201_at-0.28_profiles.png") and "control" not in f]
    for name in embedded:
        lines += [f"![{name}]({figdir}/{name})", ""]
    others = [f for f in figures if f not in embedded]
    if others:
        lines += ["Every bar of the ablation, each variant on one figure (profiles at the end and at the paper's "
                  "moment, "
                  "energies): " + ", ".join(f"[{n}]({figdir}/{n})" for n in others), ""]
    return lines


def answer(table: dict) -> list[str]:
    """The section's conclusion in words, from the verdicts (nothing typed in by hand)."""
    lines = []
    for convention in ("h", "2h"):
        setting, not_setting, unstable, undetermined = [], [], [], []
        for variant in ABLATION_VARIANTS:
            if variant == "strain":
                continue
            entry = table[(convention, variant)]
            if not entry["stable"]:
                unstable.append(variant)
                continue
            for m, label in MOMENTS:
                if entry["sets"][m] is None:
                    undetermined.append(f"`{variant}` at the {label} ({_no_zone(entry['rows'], m)})")
            if any(v is True for v in entry["sets"].values()):
                moments = [label for m, label in MOMENTS if entry["sets"][m] is True]
                setting.append(f"`{variant}` (at {' and '.join(moments)})")
            elif all(v is False for v in entry["sets"].values()):
                not_setting.append(f"`{variant}`")
        text = f"**Support = {convention}.** By the rule, "
        text += (", ".join(setting) + " set the width" if setting else "no switched mechanism sets the width")
        text += ("; " + ", ".join(not_setting) + " do not" if not_setting else "")
        text += ("; " + ", ".join(f"`{v}`" for v in unstable) + " made the bar unstable" if unstable else "")
        text += ("; no verdict for " + ", ".join(undetermined) if undetermined else "") + "."
        energy = table[(convention, "energy")]
        if energy["stable"]:
            holds = [label for m, label in MOMENTS if energy["mesh_independent"][m]]
            fails = [label for m, label in MOMENTS if not energy["mesh_independent"][m]]
            text += (f" With eq. (8) as the paper writes it (`energy`), the widths at fixed h stay within "
                     f"{MESH_TOLERANCE:.0%} of their mean over N at "
                     "" + (" and ".join(holds) if holds else "neither moment"))
            text += (f", not at the {' and '.join(fails)}." if fails and holds else ".")
        lines += [text, ""]
    for convention in ("h", "2h"):
        bare = table.get((convention, "stencil-only"))
        if bare is None or not bare["stable"]:
            continue
        independent, spread = bare["mesh_independent"], bare["spread"]
        spreads = "; ".join(" / ".join(_percent(spread[(m, k)]) for k, _ in MEASURES) + f" at the {label}"
                            for m, label in MOMENTS)
        within = " and ".join(label for m, label in MOMENTS if independent[m]) or "neither moment"
        lines += [f"**Only the stencil (support = {convention}).** With local damage and viscosity, hourglass control "
                  f"and XSPH all off, the fixed-h widths spread over N by {spreads}: within {MESH_TOLERANCE:.0%} at "
                  f"{within}. "
                  + ("The one thing left that spans the support is the corrected gradient the strain comes from, and "
                     "it alone keeps the width set by h." if all(independent.values()) else
                     "Without any stabilisation the bar does not give one clean zone at every N (see the peaks)."), ""]
    none_control = table[("control", "none")]
    default_control = table[("control", "strain")]
    if none_control["stable"] and default_control["stable"]:
        lines += ["Local damage with the support tied to dx spreads over N by "
                  + " / ".join(_percent(none_control["spread"][("end", k)]) for k, _ in MEASURES)
                  + " at the end time (the default's control: "
                  + " / ".join(_percent(default_control["spread"][("end", k)]) for k, _ in MEASURES) + ").", ""]
    return lines
