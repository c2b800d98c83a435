"""Output files, each written whole or not at all (temporary name, then an atomic rename).

- VTU frames (meshio): particles as vertex cells, point data named in full words, tensors
  flattened to 9 components (row-major), readable by ParaView and pyvista.
- A ParaView ``.pvd`` collection carrying each frame's time, rewritten after every frame, so a
  run that stops early still leaves a valid series of the frames written so far.
- CSV and JSON helpers.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np


def _file_mode() -> int:
    """The mode a plain open() would give a new file under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write(path: Path, write) -> None:
    """Call write(tmp_path) on a temporary file beside path, then rename it onto path."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _file_mode())  # mkstemp makes 0600 files; others must be able to read results
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_text(path: Path, text: str) -> None:
    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)

    atomic_write(path, write)


def write_json(path: Path, data: dict) -> None:
    write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def write_csv(path: Path, header: list[str], columns: list[np.ndarray]) -> None:
    """A CSV with an exact header line and one row per entry of the columns (repr precision)."""
    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(header)
            for row in zip(*columns):
                writer.writerow([f"{float(value):.9g}" for value in row])

    atomic_write(path, write)


FRAME_COMPRESSIONS = ("zlib", "none")
"""How VTU frames are written: zlib-compressed binary (meshio's default, at zlib's default level),
or uncompressed binary, about 1.75 times the bytes and an order of magnitude faster to write
(docs/benchmarks.md, "The small run")."""


def write_vtu(path: Path, points: np.ndarray, point_data: dict[str, np.ndarray], compression: str = "zlib") -> None:
    """Particles as VTK vertex cells with the given point data; ``compression`` one of
    FRAME_COMPRESSIONS."""
    if compression not in FRAME_COMPRESSIONS:
        raise ValueError(f"compression must be one of {FRAME_COMPRESSIONS} (got {compression!r})")
    cells = [("vertex", np.arange(points.shape[0], dtype=np.int64).reshape(-1, 1))]
    mesh = meshio.Mesh(points=np.asarray(points, dtype=np.float64), cells=cells, point_data=point_data)
    codec = None if compression == "none" else compression
    atomic_write(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu", compression=codec))


class PvdSeries:
    """A ParaView collection of VTU frames with their times, kept valid after every frame."""

    def __init__(self, directory: Path, stem: str, compression: str = "zlib"):
        self.directory = Path(directory)
        self.stem = stem
        self.compression = compression
        """One of FRAME_COMPRESSIONS."""
        self.frames: list[tuple[float, str]] = []

    @property
    def path(self) -> Path:
        return self.directory / f"{self.stem}.pvd"

    def add(self, time: float, points: np.ndarray, point_data: dict[str, np.ndarray]) -> Path:
        """Write frame number len(frames) at time [s] and relist the collection."""
        name = f"{self.stem}_{len(self.frames):04d}.vtu"
        write_vtu(self.directory / name, points, point_data, self.compression)
        self.frames.append((time, name))
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        lines += [f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(f)}/>' for t, f in self.frames]
        lines += ["  </Collection>", "</VTKFile>", ""]
        write_text(self.path, "\n".join(lines))
        return self.directory / name
