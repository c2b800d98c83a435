"""The paper's studies (Figs. 4, 5, 6) as sets of bar runs, their summaries and figures.

A study is a list of :class:`Case` objects, each one ``warpsph scenario bar`` run (or, for the
sphere studies of :mod:`warpsph.studies.study_spheres`, ``warpsph scenario specimen``) with its own
output directory under ``out/study/<study>/<case>/``. Cases run as a sweep (warpsph.parallel.sweep:
Dask distributed, each case its own process): as many at once as there are CPU cores on the CPU
device (Warp's CPU backend uses one thread per process), one after another on a GPU. A case
whose directory already holds a completed run with the same arguments is reused unless
``rerun`` is set, and one that another study of the same root ran identically is copied.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warpsph.core.analysis import PAPER_PEAK_DAMAGE, equal_stiffness_damage, load_run, measure
from warpsph.io.output import write_json
from warpsph.io.params import Material

PAPER_BARS = (101, 151, 201)
H_STUDY_VALUES = (1.25e-3, 2.25e-3, 3.25e-3)
"""The paper's Fig. 5 smoothing lengths [m] (N = 201)."""
CONTROL_SUPPORT_OVER_DX = 1.8875
"""Support/dx of the N = 151 bar at h = 2.5 mm, held fixed over N in the mesh study's control."""
STUDY_FRAMES = 10
"""VTU frames per case: enough for ParaView, small enough to keep a study's disk use modest."""


@dataclass
class Case:
    """One run of a study: a bar, unless another scenario is named."""

    name: str
    args: list[str]
    """Flags of ``warpsph scenario <scenario>`` (without --out, --device, --frames, --quiet)."""
    labels: dict = field(default_factory=dict)
    """What distinguishes the case in tables and legends (N, convention, h, model, ...)."""
    scenario: str = "bar"
    """The scenario the case runs (case.json names it unless it is the bar)."""
    frames: int = STUDY_FRAMES
    """VTU frames after t = 0 (a large specimen needs only its final state)."""


@dataclass(frozen=True)
class StudySize:
    """The bars a study runs: the paper's, or a short form small enough for the test suite."""

    bars: tuple[int, ...]
    """Particles along x of the mesh and models studies."""
    h_bar: int
    """Particles along x of the h study."""
    h_values: tuple[float, ...]
    """Smoothing lengths of the h study [m]."""
    fixed_h: float
    """The mesh and models studies' h [m]."""
    control_ratio: float
    """Support/dx held fixed by the mesh study's control."""
    extra: tuple[str, ...] = ()
    """Flags added to every case (layers, for the short form)."""


SIZES = {
    "paper": StudySize(bars=PAPER_BARS, h_bar=201, h_values=H_STUDY_VALUES, fixed_h=2.5e-3,
                       control_ratio=CONTROL_SUPPORT_OVER_DX),
    # 3 x 3 layers, h/dx from 2 to 4: every relation of the paper study at a few hundred steps
    "short": StudySize(bars=(67, 101, 134), h_bar=101, h_values=(4e-3, 6e-3, 8e-3), fixed_h=6e-3,
                       control_ratio=2.0, extra=("--layers", "3")),
}
SIZES["cpu"] = SIZES["gpu"] = SIZES["paper"]
"""The sphere studies' sizes depend on the device (warpsph.studies.study_spheres); the bars' do not."""


def study_cases(name: str, size: str = "paper", formulation: str = "ulsph") -> list[Case]:
    """The cases of one study; none depends on another's results."""
    z = SIZES[size]
    extra = list(z.extra) + (["--formulation", formulation] if formulation != "ulsph" else [])

    def case(case_name, flags, **labels):
        return Case(case_name, flags + extra, {**labels, "formulation": formulation})

    if name == "mesh":
        cases = []
        for convention, h in (("h", z.fixed_h), ("2h", z.fixed_h)):
            for n in z.bars:
                cases.append(case(f"N{n}_support-{convention}",
                                  ["--particles", str(n), "--h", f"{h:.9g}", "--kernel-support", convention],
                                  N=n, convention=convention, h=h, model="1", group=f"fixed h, support {convention}"))
        for n in z.bars:
            h = z.control_ratio * 0.2 / n
            cases.append(case(f"N{n}_fixed-ratio", ["--particles", str(n), "--h", f"{h:.9g}"], N=n, convention="h",
                              h=h, model="1", group=f"control: support/dx = {z.control_ratio:g} fixed"))
        return cases
    if name == "h":
        return [case(f"h{h * 1e3:g}mm_support-{convention}",
                     ["--particles", str(z.h_bar), "--h", f"{h:.9g}", "--kernel-support", convention],
                     N=z.h_bar, convention=convention, h=h, model="1", group=f"N = {z.h_bar}, support {convention}")
                for convention in ("h", "2h") for h in z.h_values]
    if name == "models":
        # model 2 records its profile at the D of model 1's stiffness at 0.28: the paper's moment,
        # which model 1's run would otherwise have to tell it
        matched = equal_stiffness_damage(PAPER_PEAK_DAMAGE, Material().initial_failure_strain,
                                         Material().critical_failure_strain)
        bars = [["--particles", str(n), "--h", f"{z.fixed_h:.9g}"] for n in z.bars]
        return ([case(f"N{n}_model1", [*flags, "--damage-model", "1"], N=n, convention="h", h=z.fixed_h, model="1",
                      group="model 1") for n, flags in zip(z.bars, bars)]
                + [case(f"N{n}_model2", [*flags, "--damage-model", "2", "--profile-at-damage", f"{matched:.9g}"],
                        N=n, convention="h", h=z.fixed_h, model="2", group="model 2", matched_damage=matched)
                   for n, flags in zip(z.bars, bars)])
    if name == "ablation":
        cases = []
        for convention in ("h", "2h"):
            for variant, flags in ABLATION_VARIANTS.items():
                for n in z.bars:
                    cases.append(case(f"N{n}_support-{convention}_{variant}",
                                      ["--particles", str(n), "--h", f"{z.fixed_h:.9g}", "--kernel-support",
                                       convention, *flags],
                                      N=n, convention=convention, h=z.fixed_h, model="1", variant=variant,
                                      group=f"{variant}, support {convention}"))
        for variant in ABLATION_CONTROLS:
            for n in z.bars:
                h = z.control_ratio * 0.2 / n
                cases.append(case(f"N{n}_fixed-ratio_{variant}", ["--particles", str(n), "--h", f"{h:.9g}",
                                                                  *ABLATION_VARIANTS[variant]],
                                  N=n, convention="h", h=h, model="1", variant=variant,
                                  group=f"control ({variant}): support/dx = {z.control_ratio:g} fixed"))
        return cases
    if name == "table1":
        n = z.bars[len(z.bars) // 2]
        return [case(f"N{n}_v7", ["--particles", str(n), "--h", f"{z.fixed_h:.9g}", "--velocity", "7"],
                     N=n, convention="h", h=z.fixed_h, model="1", group="Table 1 load, 7 m/s")]
    raise ValueError(f"unknown study {name!r}")


ABLATION_VARIANTS = {
    "strain": [],
    "none": ["--nonlocal", "none"],
    "energy": ["--nonlocal", "energy"],
    "energy-smooth": ["--nonlocal", "energy", "--smooth-stress"],
    "no-viscosity": ["--viscosity", "0"],
    "no-hourglass": ["--hourglass", "0"],
    "no-xsph": ["--xsph", "0"],
    "stencil-only": ["--nonlocal", "none", "--viscosity", "0", "--hourglass", "0", "--xsph", "0"],
}
"""The ablation study's mechanisms, each switched off or replaced, against the default (strain);
'stencil-only' switches off every one of them at once, leaving the corrected gradient's stencil
as the only thing that spans the support."""
ABLATION_CONTROLS = ("strain", "none")
"""Variants also run with support/dx fixed: the mesh-dependent control to compare spreads with."""

STUDIES = {
    "mesh": "Fig. 4: model 1, h = 2.5 mm, N = 101/151/201, both support conventions, and a fixed-h/dx control",
    "h": "Fig. 5: model 1, N = 201, h = 1.25/2.25/3.25 mm, both support conventions",
    "models": "Fig. 6: models 1 and 2, N = 101/151/201, compared at the end and when model 1's centre D = 0.28",
    "ablation": "what sets the width: local damage, eq. (8c)'s energy average (with and without eq. 8b), no "
                "viscosity, no hourglass control, at h = 2.5 mm, N = 101/151/201, both supports; fixed-h/dx controls",
    "table1": "Table 1's literal 7 m/s load: an elastic bar",
    "cavity": "docs/theory_specimens.md, 'Closed forms: the spherical pore': a spherical pore (nu = 0.2, 0.3) under the "
              "exact far field, a = 4, 8 voxels (16 on a "
              "GPU), and between velocity-driven grips in boxes of half-width 2.5, 4, 5 radii",
    "inclusion": "docs/theory_specimens.md, 'Closed forms: Eshelby's elastic sphere': an elastic sphere 3x stiffer and "
                 "3x softer than the matrix, the inclusion's "
                 "mean strain against Eshelby's, a = 4, 8 voxels (16 on a GPU)",
}
SPECIMEN_STUDIES = ("cavity", "inclusion")
"""Studies of specimen runs (warpsph.studies.study_spheres runs them); the others are bar studies."""
BAR_STUDIES = tuple(name for name in STUDIES if name not in SPECIMEN_STUDIES)


def _completed(case_dir: Path, args: list[str], unstable_is_a_result: bool = False, scenario: str = "bar") -> bool:
    """A finished run of these arguments (of this scenario): completed, or, where an unstable
    run is a result (an ablation's variant), recorded as unstable."""
    try:
        record = json.loads((case_dir / "run.json").read_text())
        stored = json.loads((case_dir / "case.json").read_text())
    except (OSError, ValueError):
        return False
    finished = ("completed", "unstable") if unstable_is_a_result else ("completed",)
    return (record.get("status") in finished and stored.get("args") == args
            and stored.get("scenario", "bar") == scenario)


def _same_run_elsewhere(directory: Path, args: list[str], scenario: str = "bar") -> Path | None:
    """A completed case of another study under the same root with exactly these arguments (the
    mesh study's bars are the ablation's defaults); an unstable one is never copied."""
    for stored in sorted(directory.parent.glob("*/*/case.json")):
        if stored.parent.parent != directory and _completed(stored.parent, args, scenario=scenario):
            return stored.parent
    return None


def _case_record(case: Case, args: list[str]) -> dict:
    """case.json: the bar's as it always was; another scenario's also names it."""
    record = {"name": case.name, "args": args, "labels": case.labels}
    return record if case.scenario == "bar" else {**record, "scenario": case.scenario}


def _reuse(case: Case, directory: Path, args: list[str], rerun: bool) -> str | None:
    """'reused' (a finished run in the case's directory) or 'copied from ...' (another study's
    identical run: a run is bit for bit determined by its arguments and device), else None."""
    case_dir = directory / case.name
    if not rerun and _completed(case_dir, args, unstable_is_a_result=case.labels.get("variant") is not None,
                                scenario=case.scenario):
        return "reused"
    source = None if rerun else _same_run_elsewhere(directory, args, case.scenario)
    if source is None:
        return None
    shutil.rmtree(case_dir, ignore_errors=True)
    shutil.copytree(source, case_dir)
    write_json(case_dir / "case.json", _case_record(case, args))
    return f"copied from {source.parent.name}/{source.name}"


def estimated_cost(case: Case) -> float:
    """Particles x steps x neighbours of a case: the order to start them in (longest first, so
    the parallel workers finish together)."""
    from warpsph.io.flags import parse
    from warpsph.scenarios.bar import BarParameters

    setup = parse(BarParameters, case.args)
    particles = setup.particles * setup.resolved_layers**2
    return particles * setup.steps * (setup.numerics.support_radius / setup.spacing) ** 3


def run_cases(cases: list[Case], directory: Path, device: str, rerun: bool, jobs: int | None, log,
              cost=estimated_cost) -> list[str]:
    """Run cases as a sweep (warpsph.parallel.sweep: Dask, each case its own process), as many at once as
    there are CPU cores on the CPU, one at a time on a GPU (``jobs`` overrides both), the costliest
    first (``cost(case)``, by default the bar's estimate); a case is reused, or copied from another
    study's identical run, where one finished. Returns failures: a case that did not finish, or
    went unstable where that is no result (only an ablation's variant may)."""
    from warpsph.parallel.sweep import Sweep, SweepCase, run_sweep

    directory.mkdir(parents=True, exist_ok=True)
    # a GPU runs one case at a time unless told otherwise: the paper's bars are small for a GPU,
    # so a few at once can share it (--jobs)
    workers = (jobs or 1) if device.startswith("cuda") else (jobs or os.cpu_count() or 1)
    failures, pending = [], []
    for case in sorted(cases, key=cost, reverse=True):
        args = case.args + ["--device", device, "--frames", str(case.frames)]
        status = _reuse(case, directory, args, rerun)
        if status is None:
            pending.append(SweepCase(case.name, {}, args, case.scenario, {"args": args, "labels": case.labels,
                                                                         "scenario": case.scenario}))
        else:
            log(f"  [{len(cases) - len(pending)}/{len(cases)}] {case.name}: {status}")
    if not pending:
        return failures
    by_name = {case.name: case for case in cases}
    rows = run_sweep(Sweep(cases[0].scenario, {}, pending), directory, workers=workers, rerun=True,
                     log=lambda msg: log(msg) if msg.startswith("  [") else None, table="cases.csv")
    for name, row in rows.items():
        unstable_is_a_result = by_name[name].labels.get("variant") is not None
        if row["status"] == "unstable" and not unstable_is_a_result:
            failures.append(f"{name}: unstable (exit 3)")
        elif row["status"] not in ("completed", "unstable"):
            failures.append(f"{name}: {row['status']} (exit {row.get('exit_code')}): {row.get('message', '')}")
    return failures


def summarise(cases: list[Case], directory: Path) -> list[dict]:
    """summary.csv of a study: one row per case, the labels then every measured quantity."""
    rows = []
    for case in cases:
        record = json.loads((directory / case.name / "run.json").read_text())
        row = {"case": case.name, **case.labels, "status": record["status"],
               "support": record["derived"]["support_radius"],
               "support_over_dx": record["derived"]["support_over_spacing"]}
        if record["status"] == "unstable":
            row["failure"] = record["failure"]
        else:
            row.update(measure(load_run(directory / case.name)))
        rows.append(row)
    text_keys = ("case", "convention", "group", "model", "broken", "formulation", "variant", "status", "failure")
    numeric = []
    for row in rows:
        numeric += [k for k, v in row.items() if k not in text_keys and k not in numeric and not isinstance(v, list)]

    def cell(value):
        return np.nan if value is None else float(value)

    header = ["case", "convention", "model", "status"] + numeric
    with open(directory / "summary.csv.tmp", "w", encoding="utf-8") as f:
        f.write(",".join(header) + "\n")
        for row in rows:
            values = ([row["case"], row["convention"], row["model"], row["status"]]
                      + [f"{cell(row.get(k)):.6g}" for k in numeric])
            f.write(",".join(values) + "\n")
    os.replace(directory / "summary.csv.tmp", directory / "summary.csv")
    return rows


def study_directory(out: Path, name: str, formulation: str = "ulsph") -> Path:
    """out/<study> for the paper's formulation, out/<study>-<formulation> for another."""
    return Path(out) / (name if formulation == "ulsph" else f"{name}-{formulation}")


def run_study(name: str, out: Path, device: str, rerun: bool = False, jobs: int | None = None, log=print,
              size: str = "paper", formulation: str = "ulsph") -> dict:
    """Run (or reuse) a study's cases, then write its summary.csv and figures; returns the rows."""
    from warpsph.studies.study_figures import study_figures

    directory = study_directory(out, name, formulation)
    cases = study_cases(name, size, formulation)
    log(f"study {name}: {len(cases)} cases on {device} -> {directory}")
    failures = run_cases(cases, directory, device, rerun, jobs, log)
    return finish_study(name, cases, directory, failures, summarise, study_figures,
                        {"size": size, "device": device, "formulation": formulation}, log)


def finish_study(name: str, cases: list[Case], directory: Path, failures: list[str], summary, figures, about: dict,
                 log) -> dict:
    """A study's end: refuse failed cases, then summary.csv (``summary(cases, directory)``),
    study.json (with ``about``: size, device, formulation) and ``figures(name, cases, directory)``."""
    if failures:
        raise RuntimeError(f"study {name}: {len(failures)} case(s) failed: " + "; ".join(failures))
    rows = summary(cases, directory)
    write_json(directory / "study.json", {"study": name, **about, "cases": [case.name for case in cases]})
    made = figures(name, cases, directory)
    log(f"study {name}: summary.csv and {len(made)} figure(s) in {directory}")
    return {"rows": rows, "figures": made}
