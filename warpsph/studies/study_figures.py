"""PNG figures of the studies, with the paper's panels: damage, strain, displacement and stress
profiles along the bar at the end time; the centre's stress against strain over the analytical
bilinear law; the centre's damage history; and the energy balance, as fractions of each case's
final work of the ends."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from warpsph.core.analysis import PAPER_PEAK_DAMAGE, BarRun, bilinear_stress, load_run
from warpsph.studies.plotting import save_figure

COLOURS = {101: "tab:blue", 151: "tab:orange", 201: "tab:green"}


STUDY_DPI = 72
"""Resolution of the studies' figures [dots per inch]: 1080 x 576 pixels for the profile panels.
docs/validation/ holds some fifty of them, and the tree a GPU job sends must stay small."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colour(labels: dict, k: int, sizes) -> str:
    """The paper's bars keep their colours across figures; lines of other sizes (the short form's
    N = 67, 101, 134) or of one size (the h study's) get the cycle's, so no two lines of a figure
    share one."""
    sizes = list(sizes)
    if len(set(sizes)) < len(sizes) or not set(sizes) <= set(COLOURS):
        return f"C{k}"
    return COLOURS[labels["N"]]


def _draw_law(ax, run: BarRun) -> float:
    """The bilinear law under a centre stress-strain panel; returns eps_tu."""
    m = run.material
    e0, eps_t0, eps_tu = m["youngs_modulus"], m["initial_failure_strain"], m["critical_failure_strain"]
    grid = np.linspace(0.0, 1.3 * eps_tu, 300)
    ax.plot(grid, bilinear_stress(grid, e0, eps_t0, eps_tu) / 1e6, color="0.6", lw=4, alpha=0.5, zorder=0,
            label="bilinear law")
    return eps_tu


def _slug(group: str) -> str:
    """A study group's label as a file-name part ('fixed h, support 2h' -> 'fixed-h-support-2h')."""
    return group.split(":")[0].replace(" ", "-").replace(",", "").replace("=", "").replace("/", "")


def at_moment(run: BarRun, moment: str) -> BarRun | None:
    """The run with its profile replaced by the one recorded at a moment ('at_0.28', 'at_time'),
    or None if the run never reached it."""
    if moment not in run.moments:
        return None
    return replace(run, profile=run.moments[moment])


def profile_figure(runs: list[tuple[str, BarRun, dict]], title: str, path: Path, moment_times=None) -> Path:
    """2 x 3 panels for runs given as (legend label, run, line style keywords). The profiles are
    the runs' end-time ones, or, with moment_times (one time [s] per run), those recorded at each
    case's own moment: each label then says its time, and panel (f) marks it."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
    (a_d, a_u, a_e), (a_s, a_ss, a_dt) = axes
    first = runs[0][1]
    eps_t0 = first.material["initial_failure_strain"]
    for k, (label, run, style) in enumerate(runs):
        if moment_times is not None:
            label = f"{label}, t = {moment_times[k] * 1e6:.3f} us"
            a_dt.axvline(moment_times[k] * 1e6, lw=0.6, **{key: v for key, v in style.items() if key == "color"})
        x = run.profile["x"] * 1e3
        a_d.plot(x, run.profile["damage"], label=label, **style)
        a_e.plot(x, run.profile["strain_xx"], label=label, **style)
        a_u.plot(x, run.profile["u_x"] * 1e3, label=label, **style)
        a_s.plot(x, run.profile["stress_xx"] / 1e6, label=label, **style)
        a_ss.plot(run.centre["strain_xx"], run.centre["stress_xx"] / 1e6, label=label, **style)
        a_dt.plot(run.centre["t"] * 1e6, run.centre["damage"], label=label, **style)
    a_d.set(xlabel="x [mm]", ylabel="damage D [-]", title="(a) damage", xlim=(-40, 40))
    eps0 = first.velocity / first.wave_speed
    a_e.axhline(eps_t0, color="tab:red", ls="-.", lw=0.8, label="eps_t0")
    a_e.set(xlabel="x [mm]", ylabel="strain eps_xx [-]", title="(c) strain", ylim=(-1.0 * eps0, 2.5 * eps0))
    a_u.set(xlabel="x [mm]", ylabel="displacement u_x [mm]", title="(b) displacement")
    a_s.set(xlabel="x [mm]", ylabel="P_xx [MPa]", title="(d) 1st Piola-Kirchhoff stress")
    eps_tu = _draw_law(a_ss, first)
    a_ss.set(xlabel="centre strain [-]", ylabel="centre P_xx [MPa]", title="(e) centre: stress against strain",
             xlim=(0.0, 1.3 * eps_tu))
    a_dt.axhline(PAPER_PEAK_DAMAGE, color="0.5", ls=":", lw=1, label="the paper's 0.28")
    a_dt.set(xlabel="t [us]", ylabel="centre damage [-]", title="(f) centre: damage history")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    a_d.legend(fontsize=8)
    a_ss.legend(fontsize=8)
    when = (f"profiles at t = {first.parameters['end_time'] * 1e6:.3g} us" if moment_times is None
            else "profiles at each case's own time, in the legend; (e), (f) whole runs")
    fig.suptitle(f"{title}  ({when})", fontsize=11)
    save_figure(fig, path, dpi=STUDY_DPI)
    return path


def final_external_work(run: BarRun) -> float:
    """The work the ends have done on the bar by its end time [J]: the energy figures' unit."""
    return float(run.energy["external_work"][-1])


def energy_figure(runs: list[tuple[str, BarRun, dict]], title: str, path: Path) -> Path:
    """Work done by the ends, kinetic, elastic and dissipated energy against time, per case, each
    divided by that case's final external work W_end (the ends' work at its end time), so bars of
    different cross-sections, whose energies in joules differ by their volume, compare on one
    scale: the work curve ends at 1 and the others are fractions of the work put in. The legend
    gives each case's W_end in joules; a case whose ends did no work is left out of the panels."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(16, 4), constrained_layout=True, sharex=True)
    names = ("external_work", "kinetic", "elastic", "dissipated")
    for label, run, style in runs:
        work = final_external_work(run)
        if not np.isfinite(work) or work <= 0.0:
            continue
        for k, (ax, name) in enumerate(zip(axes, names)):
            ax.plot(run.energy["t"] * 1e6, run.energy[name] / work,
                    label=f"{label} (W_end = {work:.4g} J)" if k == 0 else label, **style)
    for ax, name in zip(axes, names):
        ax.set(xlabel="t [us]", ylabel=f"{name.replace('_', ' ')} / W_end [-]", title=name.replace("_", " "))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle(f"{title}: energy balance, each curve over its case's final work of the ends W_end "
                 "(dissipated = work - kinetic - elastic)", fontsize=11)
    save_figure(fig, path, dpi=STUDY_DPI)
    return path


def study_figures(name: str, cases, directory: Path) -> list[Path]:
    """Every figure of one study, written into its directory."""
    directory = Path(directory)
    finished = [case for case in cases
                if json.loads((directory / case.name / "run.json").read_text())["status"] == "completed"]
    runs = {case.name: (case, load_run(directory / case.name)) for case in finished}  # an unstable run has no profile
    groups: dict[str, list] = {}
    for case, run in runs.values():
        groups.setdefault(case.labels["group"], []).append((case, run))
    if name == "ablation":
        return ablation_figures(runs, directory)
    figures = []
    for k, (group, members) in enumerate(groups.items()):
        lines = []
        for j, (case, run) in enumerate(members):
            labels = case.labels
            if name == "h":
                label = f"h = {labels['h'] * 1e3:g} mm (support {run.derived['support_radius'] * 1e3:g} mm)"
            else:
                label = f"N = {labels['N']}"
            dashed = name == "models" and labels["model"] == "2"
            sizes = [c.labels.get("N") for c, _ in members]
            lines.append((label, run, {"color": _colour(labels, j, sizes), "lw": 1.3, "ls": "--" if dashed else "-"}))
        if name == "models":
            continue
        slug = _slug(group)
        prefix = directory.name  # <study>, or <study>-<formulation>
        figures.append(profile_figure(lines, f"study {prefix}: {group}", directory / f"{prefix}_{slug}_profiles.png"))
        figures.append(energy_figure(lines, f"study {prefix}: {group}", directory / f"{prefix}_{slug}_energy.png"))
    if name == "models":
        sizes = sorted({case.labels["N"] for case, _ in runs.values()})  # the paper's, or the short form's
        for tag, title in (("end", "end time"), ("at-0.28", "when model 1's centre D first reaches 0.28")):
            lines, times = [], []
            for k, n in enumerate(sizes):
                for model, ls in (("1", "-"), ("2", "--")):
                    key = f"N{n}_model{model}"
                    if key not in runs:
                        continue
                    run = runs[key][1]
                    if tag == "at-0.28":  # model 2's run recorded its profile at model 1's moment
                        moment = "at_0.28" if model == "1" else "at_damage"
                        run = at_moment(run, moment)
                        if run is None:
                            continue
                        times.append(run.moments[moment]["time"])
                    lines.append((f"N = {n}, model {model}", run,
                                  {"color": _colour({"N": n}, k, sizes), "lw": 1.3, "ls": ls}))
            if lines:
                figures.append(profile_figure(lines, f"study models ({title}): model 1 solid, model 2 dashed",
                                              directory / f"models_{tag}_profiles.png",
                                              moment_times=times if tag == "at-0.28" else None))
        figures.append(energy_figure([(f"N = {n}, model {m}", runs[f"N{n}_model{m}"][1],
                                       {"color": _colour({"N": n}, k, sizes), "lw": 1.3, "ls": "-" if m == "1" else "--"})
                                      for k, n in enumerate(sizes) for m in ("1", "2") if f"N{n}_model{m}" in runs],
                                     "study models", directory / "models_energy.png"))
    if name == "mesh":  # the paper's moment of comparison: every case at its own t(D_centre = 0.28)
        for group, members in groups.items():
            recorded = [(case, at_moment(run, "at_0.28")) for case, run in members]
            recorded = [(case, run) for case, run in recorded if run is not None]
            if not recorded:
                continue
            sizes = [c.labels.get("N") for c, _ in recorded]
            lines = [(f"N = {case.labels['N']}", run, {"color": _colour(case.labels, j, sizes), "lw": 1.3})
                     for j, (case, run) in enumerate(recorded)]
            slug = _slug(group)
            figures.append(profile_figure(lines, f"study {directory.name}: {group}, when the centre's D first "
                                                 "reaches 0.28",
                                          directory / f"{directory.name}_{slug}_at-0.28_profiles.png",
                                          moment_times=[run.moments["at_0.28"]["time"] for _, run in recorded]))
    return figures


def ablation_figures(runs: dict, directory: Path) -> list[Path]:
    """The ablation study: one figure per support convention and bar, every variant on it (the
    default solid and black), profiles at the paper's moment and at the end, and energies."""
    by_bar: dict[tuple, list] = {}
    for case, run in runs.values():
        convention = "control" if "fixed-ratio" in case.name else case.labels["convention"]
        by_bar.setdefault((convention, case.labels["N"]), []).append((case, run))
    figures = []
    for (convention, n), members in sorted(by_bar.items(), key=lambda item: (item[0][0], item[0][1])):
        members.sort(key=lambda m: m[0].labels["variant"] != "strain")
        styles = [{"color": "black" if c.labels["variant"] == "strain" else f"C{k}", "lw": 1.6 if k == 0 else 1.1,
                   "ls": "-" if k < 5 else "--"} for k, (c, _) in enumerate(members)]
        title = f"study ablation: N = {n}, " + ("support/dx "
                                                "fixed" if convention == "control" else f"support {convention}")
        slug = f"ablation_{convention if convention == 'control' else 'support-' + convention}_N{n}"
        lines = [(case.labels["variant"], run, style) for (case, run), style in zip(members, styles)]
        figures.append(profile_figure(lines, title, directory / f"{slug}_profiles.png"))
        recorded = [(label, at_moment(run, "at_0.28"), style) for label, run, style in lines]
        recorded = [line for line in recorded if line[1] is not None]
        if recorded:
            figures.append(profile_figure(recorded, f"{title}, when the centre's D first reaches 0.28",
                                          directory / f"{slug}_at-0.28_profiles.png",
                                          moment_times=[run.moments["at_0.28"]["time"] for _, run, _ in recorded]))
        figures.append(energy_figure(lines, title, directory / f"{slug}_energy.png"))
    return figures


def formulation_columns_figure(columns: list[tuple[str, list[tuple[str, BarRun, dict]]]], title: str,
                               path: Path) -> Path:
    """The paper's Fig. 4 layout: one column per formulation, rows damage, strain, and the
    centre's stress against strain over the bilinear law."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, len(columns), figsize=(6.5 * len(columns), 11), constrained_layout=True,
                             squeeze=False)
    for c, (heading, lines) in enumerate(columns):
        a_d, a_e, a_ss = axes[:, c]
        first = lines[0][1]
        for label, run, style in lines:
            x = run.profile["x"] * 1e3
            a_d.plot(x, run.profile["damage"], label=label, **style)
            a_e.plot(x, run.profile["strain_xx"], label=label, **style)
            a_ss.plot(run.centre["strain_xx"], run.centre["stress_xx"] / 1e6, label=label, **style)
        eps_tu = _draw_law(a_ss, first)
        eps0 = first.velocity / first.wave_speed
        a_d.set(title=f"{heading}: damage", xlabel="x [mm]", ylabel="D [-]", xlim=(-30, 30))
        a_e.set(title=f"{heading}: strain", xlabel="x [mm]", ylabel="eps_xx [-]", ylim=(-1.0 * eps0, 2.5 * eps0))
        a_ss.set(title=f"{heading}: centre stress-strain", xlabel="centre strain [-]", ylabel="P_xx [MPa]",
                 xlim=(0.0, 1.3 * eps_tu))
        for ax in (a_d, a_e, a_ss):
            ax.grid(alpha=0.3)
        a_d.legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    save_figure(fig, path, dpi=STUDY_DPI)
    return path
