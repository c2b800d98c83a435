"""PNG pictures of a specimen run: damage on the three mid-slices, the damage iso-surface in 3D
(pyvista, offscreen) and the stress-strain response.

Reads only the run's own files (run.json, response.csv, the last VTU frame), so the pictures can
be remade from any output directory. Lengths on the pictures are in micrometres, stresses in MPa,
strains in percent; the particles sit one per voxel, so the last frame's reference positions
rebuild the voxel lattice, with the pores (voxels without a particle) left blank.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

VOID = -1
"""Phase of a voxel without a particle (a pore)."""
UM = 1e6
"""Micrometres per metre: the pictures' length unit."""
DAMAGE_MAP, VOID_COLOUR, PHASE_LINE = "magma_r", "#8fb3d9", "#00a0b0"
"""Damage 0 light, 1 dark, perceptually uniform; pores a pale blue no damage shade takes; phase
boundaries a teal that stays visible on both ends of the damage map."""


@dataclass
class Lattice:
    """The last frame on the voxel lattice: arrays of shape (nx, ny, nz), index = voxel."""

    origin: np.ndarray  # centre of voxel (0, 0, 0) [m]
    spacing: float  # voxel edge dx [m]
    damage: np.ndarray  # D [-], NaN in pores
    phase: np.ndarray  # material_id, a rigid body its own phase above them, VOID in pores
    time: float  # the frame's time [s]

    def centres(self, axis: int) -> np.ndarray:
        """Voxel centres along axis [m]."""
        return self.origin[axis] + self.spacing * np.arange(self.damage.shape[axis])


def read_response(run_dir: Path) -> dict[str, np.ndarray]:
    """response.csv by column name (any extra columns kept), each an array in SI units."""
    with open(Path(run_dir) / "response.csv", newline="") as f:
        rows = list(csv.reader(f))
    values = np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return {name: values[:, k] for k, name in enumerate(rows[0])}


def last_frame(run_dir: Path, record: dict) -> dict | None:
    """The last frame run.json lists ({"file": name, "time": seconds}), else the last VTU file of
    the series there (time unknown: NaN); None when there is none."""
    frames = record.get("frames") or [{"file": p.name, "time": float("nan")}
                                      for p in sorted(Path(run_dir).glob(f"{record['scenario']}_*.vtu"))]
    return frames[-1] if frames else None


def missing_input(run_dir: Path, record: dict) -> str | None:
    """The first file the pictures need that run_dir lacks, or None."""
    frame = last_frame(run_dir, record)
    if frame is None:
        return "VTU frame"
    for name in ("response.csv", frame["file"]):
        if not (Path(run_dir) / name).is_file():
            return name
    with open(Path(run_dir) / "response.csv", newline="") as f:
        header = next(csv.reader(f), [])
    return next((f"{name} column in response.csv" for name in ("applied_strain", "axial_stress")
                 if name not in header), None)


def read_last_frame(run_dir: Path, record: dict) -> Lattice:
    """The run's last VTU frame, put back on its voxel lattice."""
    import pyvista as pv

    frame = last_frame(run_dir, record)
    mesh = pv.read(Path(run_dir) / frame["file"])
    x = np.asarray(mesh.point_data["reference_position"], dtype=float)
    dx = float(record.get("derived", {}).get("spacing") or np.diff(np.unique(x[:, 0])).min())
    origin = x.min(axis=0)
    index = np.rint((x - origin) / dx).astype(int)
    shape = tuple(index.max(axis=0) + 1)
    damage, phase = np.full(shape, np.nan), np.full(shape, VOID)
    cell = tuple(index.T)
    damage[cell] = mesh.point_data["damage"]
    material = np.asarray(mesh.point_data["material_id"], dtype=int)
    body = np.asarray(mesh.point_data["body_id"], dtype=int) if "body_id" in mesh.point_data else None
    # Each rigid body its own phase, so that two bodies that touch are still outlined apart.
    phase[cell] = material if body is None else np.where(body < 0, material, material.max() + 1 + body)
    return Lattice(origin, dx, damage, phase, float(frame["time"]))


def describe(record: dict) -> str:
    """One line naming the specimen: feature, voxels, load."""
    p, d = record["parameters"], record.get("derived", {})
    dx = d.get("spacing", p["spacing"]) * UM
    shape = d.get("image_shape")
    n = d.get("edge_voxels") or p.get("edge_voxels")
    if shape:
        size = f"{'x'.join(map(str, shape[::-1]))} voxels of {dx:.3g} µm"
    else:
        size = f"{n}³ voxels of {dx:.3g} µm" if n else f"dx {dx:.3g} µm"
    feature = "image" if (p.get("microstructure") or {}).get("image") else p["generate"]
    return f"{feature}, {size}, {p['loading']} along {p['axis']} ({p['boundary']})"


def applied_strain_at(response: dict[str, np.ndarray], time: float) -> float | None:
    """The nominal strain [-] at time [s], interpolated in response.csv; None when unknown."""
    if not np.isfinite(time) or "applied_strain" not in response or "t" not in response:
        return None
    return float(np.interp(time, response["t"], response["applied_strain"]))


def phase_edges(phase: np.ndarray, extent: tuple[float, float, float, float]) -> np.ndarray:
    """Segments ((x0, y0), (x1, y1)) along the voxel faces between different phases of a 2D
    slice phase[i, j] (i along the horizontal), in the units of extent = (left, right, bottom, top)."""
    ni, nj = phase.shape
    hx, hy = (extent[1] - extent[0]) / ni, (extent[3] - extent[2]) / nj
    segments = []
    for i, j in zip(*np.nonzero(phase[1:, :] != phase[:-1, :])):
        x = extent[0] + (i + 1) * hx
        segments.append(((x, extent[2] + j * hy), (x, extent[2] + (j + 1) * hy)))
    for i, j in zip(*np.nonzero(phase[:, 1:] != phase[:, :-1])):
        y = extent[2] + (j + 1) * hy
        segments.append(((extent[0] + i * hx, y), (extent[0] + (i + 1) * hx, y)))
    return np.array(segments).reshape(-1, 2, 2)


def slice_layers(damage: np.ndarray, axis: int) -> tuple[list[int], list[str]]:
    """The voxel layer each panel cuts, by its normal x, y, z, and what it is: normal to the load
    (``axis``) the most damaged layer (the largest sum of D, the crack), and along it the layers
    through the damage's centroid (D-weighted), so that a crack off the centre is cut where it
    is; without damage, the centre layers (an even count has none: the one just above it)."""
    d = np.nan_to_num(damage, nan=0.0)
    layers, kinds = [], []
    for normal in range(3):
        other = tuple(a for a in range(3) if a != normal)
        per_layer = d.sum(axis=other)
        if not per_layer.any():
            layers.append(d.shape[normal] // 2)
            kinds.append("mid-slice")
        elif normal == axis:
            layers.append(int(np.argmax(per_layer)))
            kinds.append("most damaged")
        else:
            centroid = float((per_layer * np.arange(per_layer.size)).sum() / per_layer.sum())
            layers.append(int(round(centroid)))
            kinds.append("through the damage")
    return layers, kinds


def plot_slices(lattice: Lattice, strain: float | None, title: str, output: Path, axis: int = 0) -> Path:
    """damage_slices.png: D on three planes normal to x, y and z (:func:`slice_layers`: the most
    damaged one normal to the load ``axis``, the two along it through the damage), the phase
    boundaries and pores outlined, one colour bar (D from 0 to 1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Patch

    from warpsph.studies.plotting import save_figure

    cmap = plt.get_cmap(DAMAGE_MAP).with_extremes(bad=VOID_COLOUR)
    fig, axes = plt.subplots(1, 3, figsize=(14.5, 5.2), constrained_layout=True)
    layers, kinds = slice_layers(lattice.damage, axis)
    for normal, ax in enumerate(axes):
        across = [a for a in range(3) if a != normal]  # the panel's horizontal and vertical axes
        k = layers[normal]
        take = [slice(None)] * 3
        take[normal] = k
        damage, phase = lattice.damage[tuple(take)], lattice.phase[tuple(take)]
        lo = [lattice.centres(a)[0] - lattice.spacing / 2 for a in across]
        hi = [lattice.centres(a)[-1] + lattice.spacing / 2 for a in across]
        extent = (lo[0] * UM, hi[0] * UM, lo[1] * UM, hi[1] * UM)
        image = ax.imshow(damage.T, origin="lower", extent=extent, cmap=cmap, vmin=0.0, vmax=1.0,
                          interpolation="nearest")
        ax.add_collection(LineCollection(phase_edges(phase, extent), colors=PHASE_LINE, linewidths=1.6))
        at = lattice.centres(normal)[k] * UM
        ax.set_title(f"{'xyz'[normal]} = {at:+.3g} µm ({kinds[normal]})", fontsize=13)
        ax.set_xlabel(f"{'xyz'[across[0]]} [µm]", fontsize=12)
        ax.set_ylabel(f"{'xyz'[across[1]]} [µm]", fontsize=12)
        ax.tick_params(labelsize=10)
    bar = fig.colorbar(image, ax=axes, shrink=0.85, pad=0.02)
    bar.set_label("damage D [-]", fontsize=12)
    handles = [Patch(facecolor="none", edgecolor=PHASE_LINE, lw=1.6, label="phase boundary")]
    if (lattice.phase == VOID).any():
        handles.append(Patch(facecolor=VOID_COLOUR, label="pore (no particle)"))
    fig.legend(handles=handles, loc="outside lower center", fontsize=11, frameon=False, ncol=len(handles))
    at = f"applied strain {strain * 100:.3g} %" if strain is not None else "last frame"
    fig.suptitle(f"damage at {at}: {title}", fontsize=14)
    save_figure(fig, output, dpi=110)
    return output


def _surface(pv, values: np.ndarray, lattice: Lattice, level: float):
    """The iso-surface values = level of a voxel field, in µm; padded with a layer of zeros so
    that a region touching the box's faces comes out closed."""
    padded = np.pad(np.nan_to_num(values, nan=0.0), 1)
    grid = pv.ImageData(dimensions=padded.shape, spacing=(lattice.spacing * UM,) * 3,
                        origin=(lattice.origin - lattice.spacing) * UM)
    grid.point_data["v"] = padded.ravel(order="F")
    return grid.contour([level], scalars="v")


def plot_isosurface(lattice: Lattice, level: float, axis: int, title: str, output: Path) -> tuple[Path, str]:
    """damage_isosurface.png: the surface D = level (or, where D never reaches it, D = half the
    peak) coloured by the position along the loading axis [µm], inside the specimen's outline,
    with the inclusions, rigid bodies and pores translucent; an isometric camera. Returns the
    path and a note on the level drawn."""
    import pyvista as pv
    from matplotlib.image import imsave
    from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

    from warpsph.io.output import atomic_write

    pv.OFF_SCREEN = True  # no display here; set before the first Plotter, or VTK tries X first
    vtkObject.GlobalWarningDisplayOff()  # and with no display VTK reports each X connection it fails
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    peak = float(np.nanmax(lattice.damage)) if np.isfinite(lattice.damage).any() else 0.0
    drawn = level if peak >= level else peak / 2
    note = (f"D = {level:g}" if peak >= level else f"peak D {peak:.3g} < {level:g}: drawn at D = {drawn:.3g}"
            if peak > 0 else "no damage in the last frame")
    plotter = pv.Plotter(off_screen=True, window_size=(1400, 1100))
    plotter.set_background("white")
    corner = (lattice.origin - lattice.spacing / 2) * UM
    box = pv.ImageData(dimensions=np.array(lattice.damage.shape) + 1, spacing=(lattice.spacing * UM,) * 3,
                       origin=corner)
    plotter.add_mesh(box.outline(), color="black", line_width=2)
    counts = np.bincount(lattice.phase[lattice.phase != VOID].ravel())
    others = (lattice.phase != VOID) & (lattice.phase != counts.argmax())  # all but the matrix
    inside, cut = others | (lattice.phase == VOID), ""
    for mask, colour, label in ((others, "#4a7bb7", "inclusions / rigid bodies"),
                                (lattice.phase == VOID, "#7f7f7f", "pores")):
        if mask.any():
            plotter.add_mesh(_surface(pv, mask.astype(float), lattice, 0.5), color=colour, opacity=0.3,
                             smooth_shading=True, label=label)
    name = "xyz"[axis]
    if peak > 0:
        surface = _surface(pv, lattice.damage, lattice, drawn)
        if surface.n_points and inside.any():
            # Damage wraps the inclusions and pores it starts from: cut away the octant facing the
            # camera (view_isometric looks from +x +y +z), else the surface hides them.
            (cx, cy, cz), (hx, hy, hz) = box.center, np.array(box.bounds[1::2]) + lattice.spacing * UM
            surface = surface.clip_box((cx, hx, cy, hy, cz, hz), invert=True)
            cut = ", front octant cut away"
        if surface.n_points:
            surface.point_data[f"{name} [µm]"] = surface.points[:, axis]
            plotter.add_mesh(surface, scalars=f"{name} [µm]", cmap="viridis", smooth_shading=True,
                             scalar_bar_args=dict(title=f"surface coloured by {name}, the loading axis [µm]",
                                                  color="black", vertical=False, position_x=0.55, position_y=0.03,
                                                  width=0.4, height=0.07, title_font_size=20, label_font_size=18,
                                                  fmt="%.1f"))
    plotter.show_bounds(bounds=box.bounds, xtitle="x [µm]", ytitle="y [µm]", ztitle="z [µm]", grid=False,
                        location="outer", ticks="outside", color="black", font_size=20, fmt="%.0f",
                        use_2d=True)  # 3D text (vtkVectorText) has no µ
    plotter.add_text(f"damage iso-surface, {note}{cut}\n{title}", position="upper_left", font_size=13, color="black")
    if inside.any():
        plotter.add_legend(bcolor="white", face="rectangle", size=(0.24, 0.07), loc="lower left")
    plotter.view_isometric()
    plotter.camera.zoom(0.9)
    image = plotter.screenshot(return_img=True)
    plotter.close()
    atomic_write(output, lambda tmp: imsave(tmp, image, format="png"))
    return output, note


def plot_response(response: dict[str, np.ndarray], record: dict, title: str, output: Path) -> Path:
    """response.png: axial stress [MPa] against applied strain [%], the damaged volume fraction
    on a second axis, the peak (largest |stress|) and the damage onset marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warpsph.studies.plotting import save_figure

    strain, stress = response["applied_strain"] * 100, response["axial_stress"] / 1e6
    fig, ax = plt.subplots(figsize=(9, 6.5), constrained_layout=True)
    ax.plot(strain, stress, color="black", lw=2, label="axial stress")
    k = int(np.argmax(np.abs(stress)))
    ax.plot(strain[k], stress[k], "o", ms=10, mfc="none", mec="tab:red", mew=2,
            label=f"peak {stress[k]:.3g} MPa at {strain[k]:.3g} %")
    onset = record.get("response", {}).get("damage_onset")
    if onset:
        ax.axvline(onset["applied_strain"] * 100, color="0.5", ls=":", lw=1.5,
                   label=f"damage onset at {onset['applied_strain'] * 100:.3g} %")
    ax.set_xlabel("applied strain [%]", fontsize=13)
    ax.set_ylabel("axial stress [MPa]", fontsize=13)
    ax.grid(alpha=0.3)
    lines = ax.get_legend_handles_labels()
    if "damaged_volume_fraction" in response:
        right = ax.twinx()
        right.plot(strain, response["damaged_volume_fraction"], color="tab:orange", lw=2,
                   label="damaged volume fraction")
        right.set_ylim(0.0, 1.0)
        right.set_ylabel("damaged volume fraction [-]", fontsize=13, color="tab:orange")
        right.tick_params(axis="y", colors="tab:orange")
        lines = [a + b for a, b in zip(lines, right.get_legend_handles_labels())]
        ax.set_zorder(right.get_zorder() + 1)  # the stress curve and its marks over the fraction's
        ax.patch.set_visible(False)
    fig.legend(*lines, loc="outside lower center", ncol=2, fontsize=11, frameon=False)
    ax.set_title(f"stress-strain response: {title}", fontsize=13)
    save_figure(fig, output, dpi=110)
    return output


def plot_specimen_run(run_dir: Path, output_dir: Path | None = None, level: float = 0.5) -> list[str]:
    """Write damage_slices.png, damage_isosurface.png (the surface D = level [-]) and response.png
    into output_dir (default run_dir); one line per file written."""
    run_dir = Path(run_dir)
    output_dir = Path(output_dir) if output_dir is not None else run_dir
    output_dir.mkdir(parents=True, exist_ok=True)
    record = json.loads((run_dir / "run.json").read_text())
    response = read_response(run_dir)
    lattice = read_last_frame(run_dir, record)
    title = describe(record)
    axis = "xyz".index(record["parameters"]["axis"])
    lines = [str(plot_slices(lattice, applied_strain_at(response, lattice.time), title,
                             output_dir / "damage_slices.png", axis))]
    path, note = plot_isosurface(lattice, level, axis, title, output_dir / "damage_isosurface.png")
    lines.append(f"{path} ({note})")
    lines.append(str(plot_response(response, record, title, output_dir / "response.png")))
    return lines
