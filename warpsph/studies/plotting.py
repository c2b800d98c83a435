"""PNG figures of a bar run: profiles along the bar and the centre's stress-strain curve.

Reads only the run's own files (profile.csv, centre.csv, run.json), so a figure can be remade
from any output directory without rerunning.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warpsph.core.analysis import bilinear_stress, load_run


def plot_bar_run(run_dir: Path, output: Path) -> Path:
    """Four panels: damage, strain, stress profiles at the end time; centre stress against strain."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    run = load_run(run_dir)
    profile, centre = run.profile, run.centre
    params, derived = record["parameters"], record["derived"]
    material = params["material"]
    x_mm = profile["x"] * 1e3
    eps0 = derived["wave_strain"]

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    ax = axes[0, 0]
    ax.plot(x_mm, profile["damage"], "o-", ms=3, color="tab:red")
    ax.set(xlabel="x [mm]", ylabel="damage D [-]", title="damage at the end time", ylim=(-0.03, 1.05))
    summary = record.get("damage", {})
    if summary:
        ax.text(0.02, 0.95, f"peak {summary['peak_damage']:.3f}\nwidth D > 0.5 peak: "
                f"{summary['width_half_peak'] * 1e3:.1f} mm\nwidth D > 1e-3: {summary['width_above_1e-3'] * 1e3:.1f} "
                "mm",
                transform=ax.transAxes, va="top", fontsize=9)
    ax = axes[0, 1]
    ax.plot(x_mm, profile["strain_xx"], "o-", ms=3, color="tab:blue", label="SPH, section mean")
    ax.axhline(eps0, color="0.5", ls="--", lw=1, label="v/c (one wave)")
    ax.axhline(2 * eps0, color="0.5", ls=":", lw=1, label="2v/c (waves met)")
    ax.axhline(material["initial_failure_strain"], color="tab:red", ls="-.", lw=1, label="eps_t0")
    ax.set(xlabel="x [mm]", ylabel="strain eps_xx [-]", title="strain at the end time")
    top = max(3 * eps0, 1.2 * material["initial_failure_strain"])
    ax.set_ylim(-0.5 * eps0, top)
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    ax.plot(x_mm, profile["stress_xx"] / 1e6, "o-", ms=3, color="tab:green")
    ax.set(xlabel="x [mm]", ylabel="stress P_xx [MPa]", title="1st Piola-Kirchhoff stress at the end time")
    ax = axes[1, 1]
    strain = centre["strain_xx"]
    grid = np.linspace(0.0, max(float(strain.max()), material["critical_failure_strain"]) * 1.02, 300)
    law = bilinear_stress(grid, material["youngs_modulus"], material["initial_failure_strain"],
                          material["critical_failure_strain"])
    ax.plot(grid, law / 1e6, color="0.6", lw=3, label="bilinear law (docs/theory.md, 'The damage law and its closed "
                                                      "forms')")
    ax.plot(strain, centre["stress_xx"] / 1e6, color="tab:purple", lw=1.2, label="centre station, SPH")
    ax.set(xlabel="strain eps_xx [-]", ylabel="stress P_xx [MPa]", title="centre: stress against strain",
           xlim=(0.0, 1.5 * material["critical_failure_strain"]))
    if strain.max() > 1.5 * material["critical_failure_strain"]:
        ax.text(0.98, 0.5, f"(crack opens on to strain {strain.max():.2f})", transform=ax.transAxes, ha="right",
                fontsize=8)
    ax.legend(fontsize=8)
    fig.suptitle(f"bar N = {params['particles']}, {params['layers']}x{params['layers']} layers, "
                 f"h = {params['numerics']['smoothing_length'] * 1e3:g} mm (support "
                 f"{derived['support_radius'] * 1e3:g} mm), damage model "
                 f"{material.get('damage_model', params['numerics'].get('damage_model'))}, "
                 f"v = {params['velocity']:.4g} m/s, t = {params['end_time'] * 1e6:.3g} us, "
                 f"{params['numerics'].get('formulation', 'ulsph')}, device {record['device']}",
                 fontsize=10)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, output, dpi=110)
    return output


def save_figure(fig, path: Path, dpi: int) -> None:
    """Save a matplotlib figure as PNG whole or not at all (temporary name, then rename), and
    close it, also when saving fails."""
    import matplotlib.pyplot as plt

    from warpsph.io.output import atomic_write

    try:
        atomic_write(Path(path), lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    finally:
        plt.close(fig)
