"""Synthetic microstructures in physical units: spherical grains and pores in a matrix and
their voxel images (host code, numpy only).

Grains are placed by random sequential addition (RSA) in a cube [0, edge]^3 [m], then voxelised at
any voxel size: the grains are the geometry, an image is one resolution of it. Images are indexed
(z, y, x) as in :mod:`warpsph.io.images`, whose :func:`~warpsph.io.images.connected_bodies` (the rigid
bodies of an image) this module re-exports. Bad inputs raise
:class:`warpsph.io.params.ParameterError`.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np

from warpsph.io.images import connected_bodies, label_counts
from warpsph.io.params import ParameterError

__all__ = ["COX_FRACTIONS", "Grain", "connected_bodies", "expected_volume_in_box", "generate_cox_grains",
           "random_grains", "volume_fractions", "voxelise"]

# Random sequential addition of equal spheres jams at a volume fraction of about 0.38 in 3D:
# a larger target would spend its attempts and fail (a spread of radii packs a little denser,
# the gap a little looser).
RSA_JAMMING = 0.38
# A grain that finds no room is dropped (its phase tops up later with others, which may be
# smaller); this many in a row mean the packing is jammed for every size still drawn.
MAX_DROPPED = 16
COX_FRACTIONS = {2: 0.15, 3: 0.15, 0: 0.03}
"""The default volume fractions: quartz (2), calcite (3), pores (0) in a clay background (1)."""


@dataclass(frozen=True)
class Grain:
    """A spherical grain or pore."""

    centre: tuple[float, float, float]
    """Centre (x, y, z) [m]."""
    radius: float
    """Radius [m]."""
    label: int
    """Label of its voxels."""


def _unit_ball(n: int = 24) -> np.ndarray:
    """Cell centres of an n^3 lattice on [-1, 1]^3 inside the unit ball: a quadrature of the
    share of a grain that lies in the box."""
    t = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    p = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    return p[(p ** 2).sum(axis=1) < 1.0]


_BALL = _unit_ball()


def expected_volume_in_box(radius, edge: float):
    """Mean volume [m^3] of a sphere of radius r <= edge inside a cube of that edge, its centre
    uniform in the cube: the integral over the ball of prod_i (1 - |u_i| / L)."""
    r, L = np.asarray(radius, float), edge
    return 4.0 / 3.0 * math.pi * r**3 - 1.5 * math.pi * r**4 / L + 1.6 * r**5 / L**2 - r**6 / (6.0 * L**3)


def _volume_in_box(centre: np.ndarray, radius: float, edge: float) -> float:
    """Volume [m^3] of a grain inside the box: exact when whole, by the lattice when cut."""
    full = 4.0 / 3.0 * math.pi * radius**3
    if np.all(centre - radius >= 0.0) and np.all(centre + radius <= edge):
        return full
    p = centre + radius * _BALL
    return full * np.count_nonzero(np.all((p >= 0.0) & (p <= edge), axis=1)) / len(_BALL)


def random_grains(edge: float, fractions: dict, radius_range=(5.0e-6, 25.0e-6), gap: float = 0.0, seed: int = 0,
                  attempts: int = 20000) -> list[Grain]:
    """Non-overlapping spherical grains in the cube [0, edge]^3 [m] by random sequential addition.

    fractions: label -> target volume fraction of the box [-] (label 0 for pores), in total at
    most 0.38. Radii are uniform in radius_range [m]; centres are uniform in the box, so grains may
    be cut by its faces (their volume counts only inside). Every pair is at least gap [m] apart
    surface to surface: to keep grains apart as bodies (26-connectivity) at every resolution
    they will be voxelised at, pass sqrt(3) times the coarsest voxel size (the distance of the
    centres of two corner-touching voxels; one voxel is not enough). Each phase draws radii
    until their mean in-box volume reaches its target; all radii are inserted largest first
    (ties by label), each with at most ``attempts`` random centres; a grain that finds no room, or would take its phase more than
    half a smallest grain past its target, is dropped. A phase still short then takes more
    radii, drawn as before but below the radius of the last grain dropped for want of room (near
    jamming only smaller grains fit) and small enough to fit that band, until it is within half
    a smallest grain of its target. Reproducible from seed."""
    edge = _positive("edge", edge)
    gap = float(gap)
    if not (math.isfinite(gap) and gap >= 0.0):
        raise ParameterError("gap", gap, "a finite number >= 0 [m]")
    r_min, r_max = _radius_range(radius_range, edge)
    targets = _targets(fractions, edge)
    if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
        raise ParameterError("attempts", attempts, "an integer >= 1")
    rng = np.random.default_rng(seed)

    radii, owners = [], []
    for label, target in targets.items():
        drawn = 0.0
        while drawn < target:
            radius = rng.uniform(r_min, r_max)
            radii.append(radius)
            owners.append(label)
            drawn += float(expected_volume_in_box(radius, edge))
    order = np.lexsort((np.asarray(owners), -np.asarray(radii)))
    # the cut grains' share of the box fluctuates about its mean: a phase still short of its
    # target after its drawn radii takes more, inserted after them
    queue = [(owners[i], radii[i]) for i in order]
    queue_position, drawn_count, top_up_max = 0, len(queue), r_max

    packing = _Packing(edge, r_min, r_max, gap)
    grains: list[Grain] = []
    reached = dict.fromkeys(targets, 0.0)
    done = set()
    slack = 2.0 / 3.0 * math.pi * r_min**3  # half a smallest grain: each phase ends within it of its target
    dropped = 0  # grains in a row that found no room
    while True:
        if queue_position == len(queue):
            short = [label for label in targets if label not in done]
            if not short:
                break
            for label in short:
                room = targets[label] + slack - reached[label]
                if room < 2.0 * slack:  # not even a smallest grain fits in the band
                    done.add(label)
                else:  # a radius whose whole grain fits
                    fill = (0.75 * room / math.pi) ** (1.0 / 3.0)
                    queue.append((label, rng.uniform(r_min, min(top_up_max, fill))))
            continue
        label, radius = queue[queue_position]
        queue_position += 1
        # a centre in the box holds at least an eighth of its grain inside
        if label in done or reached[label] + math.pi / 6.0 * radius**3 > targets[label] + slack:
            continue
        centre = packing.place(rng, radius, attempts)
        if centre is None:
            if queue_position > drawn_count:
                top_up_max = radius  # near jamming, only grains smaller than a dropped one still fit
            dropped += 1
            if dropped > MAX_DROPPED:
                raise ParameterError("fractions", dict(fractions), f"reachable by random sequential addition with "
                                     f"gap {gap:g} m in {attempts} attempts per grain (label {label} reached "
                                     f"{reached[label] / edge**3:.4f} of its {targets[label] / edge**3:g})")
            continue
        dropped = 0
        volume = _volume_in_box(centre, radius, edge)
        if reached[label] + volume > targets[label] + slack:
            continue  # smaller grains may follow
        packing.add(centre, radius)
        grains.append(Grain((float(centre[0]), float(centre[1]), float(centre[2])), float(radius), int(label)))
        reached[label] += volume
        if reached[label] >= targets[label] - slack:
            done.add(label)
    return grains


class _Packing:
    """The grains placed so far, for fast overlap checks of candidate centres.

    A cell grid of cells at least 2 r_max + gap wide: a candidate can only conflict with grains of
    its own and the 26 adjacent cells (slot 0 is a sentinel grain far away, so empty slots cost no
    branch). Near jamming almost every candidate fails, so a fine grid first marks the space that
    is certainly excluded (a fine cell wholly within r_i + r_min + gap of a grain, excluded for
    every radius still to come): those candidates are rejected by one look-up, the others checked
    exactly. The result is the same as checking every candidate exactly."""

    def __init__(self, edge: float, r_min: float, r_max: float, gap: float):
        self.edge, self.r_min, self.gap = edge, r_min, gap
        self.n = max(1, int(edge // (2.0 * r_max + gap)))
        self.width = edge / self.n
        side = self.n + 2  # a ring of empty cells: neighbours of a face cell need no clipping
        self.members = np.zeros((side**3, 4), np.int64)
        self.count = np.zeros(side**3, np.int64)
        self.centres = np.full((64, 3), 1.0e30)
        self.radii = np.zeros(64)
        self.size = 1
        d = np.arange(-1, 2)
        self.offsets = ((d[:, None, None] * side + d[None, :, None]) * side + d[None, None, :]).ravel()
        # half the smallest radius resolves the free space; 256 a side caps the grid at 16 MB
        self.fine = min(256, math.ceil(edge / (0.5 * r_min)))
        self.h = edge / self.fine
        self.excluded = np.zeros((self.fine,) * 3, bool)

    def _cells(self, points: np.ndarray) -> np.ndarray:
        cell = np.minimum((points // self.width).astype(np.int64), self.n - 1) + 1
        side = self.n + 2
        return (cell[..., 2] * side + cell[..., 1]) * side + cell[..., 0]

    def place(self, rng, radius: float, attempts: int):
        """A random centre at least gap from every placed grain, or None after ``attempts`` tries.
        Candidates come in growing batches; the first that fits wins."""
        tried, batch = 0, 64
        while tried < attempts:
            count = min(batch, attempts - tried)
            candidates = rng.uniform(0.0, self.edge, (count, 3))
            tried += count
            batch = min(2 * batch, 4096)
            f = np.minimum((candidates // self.h).astype(np.int64), self.fine - 1)
            open_ = candidates[~self.excluded[f[:, 0], f[:, 1], f[:, 2]]]
            if len(open_) == 0:
                continue
            near = self.members[self._cells(open_)[:, None] + self.offsets[None, :]].reshape(len(open_), -1)
            d2 = ((open_[:, None, :] - self.centres[near]) ** 2).sum(axis=2)
            ok = np.all(d2 >= (self.radii[near] + radius + self.gap) ** 2, axis=1)
            if ok.any():
                return open_[np.argmax(ok)]
        return None

    def add(self, centre: np.ndarray, radius: float) -> None:
        if self.size == len(self.radii):
            self.centres = np.concatenate([self.centres, np.full_like(self.centres, 1.0e30)])
            self.radii = np.concatenate([self.radii, np.zeros_like(self.radii)])
        self.centres[self.size], self.radii[self.size] = centre, radius
        cell = int(self._cells(centre))
        if self.count[cell] == self.members.shape[1]:
            self.members = np.concatenate([self.members, np.zeros_like(self.members)], axis=1)
        self.members[cell, self.count[cell]] = self.size
        self.count[cell] += 1
        self.size += 1
        # a fine cell is excluded when its farthest corner is inside the exclusion sphere; the
        # factor keeps rounding on the safe side
        reach = radius + self.r_min + self.gap - 0.5 * math.sqrt(3.0) * self.h * (1.0 + 1e-9)
        if reach <= 0.0:
            return
        lo = np.maximum(0, np.floor((centre - reach) / self.h).astype(np.int64))
        hi = np.minimum(self.fine, np.ceil((centre + reach) / self.h).astype(np.int64) + 1)
        x, y, z = (((np.arange(a, b) + 0.5) * self.h - c) ** 2 for a, b, c in zip(lo, hi, centre))
        inside = (x[:, None, None] + y[None, :, None] + z[None, None, :]) < reach**2
        self.excluded[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= inside


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ParameterError(name, value, "a finite number > 0 [m]")
    return float(value)


def _radius_range(radius_range, edge: float) -> tuple[float, float]:
    try:
        r_min, r_max = (float(r) for r in radius_range)
    except (TypeError, ValueError):
        raise ParameterError("radius_range", radius_range, "two radii (r_min, r_max) [m]")
    if not (math.isfinite(r_max) and 0.0 < r_min <= r_max <= edge / 2):
        raise ParameterError("radius_range", radius_range, f"(r_min, r_max) [m] with 0 < r_min <= r_max <= edge/2 "
                             f"= {edge / 2:g}")
    return r_min, r_max


def _targets(fractions, edge: float) -> dict[int, float]:
    """label -> target in-box volume [m^3], checked."""
    if not isinstance(fractions, dict) or not fractions:
        raise ParameterError("fractions", fractions, "a dict of label -> volume fraction")
    for label, fraction in fractions.items():
        if isinstance(label, bool) or not isinstance(label, (int, np.integer)):
            raise ParameterError("fractions", fractions, f"integer labels as keys (got key {label!r})")
        if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0.0 <= fraction <= 1.0:
            raise ParameterError(f"fractions[{label}]", fraction, "a volume fraction in [0, 1]")
    total = sum(fractions.values())
    if total > RSA_JAMMING:
        raise ParameterError("fractions", total, f"a total of at most {RSA_JAMMING} (random sequential addition of "
                             "spheres jams near 0.38 in 3D)")
    return {int(label): float(f) * edge**3 for label, f in fractions.items() if f > 0.0}


def voxelise(grains, shape, voxel_size: float, background: int = 1) -> np.ndarray:
    """The (z, y, x) label image of shape (NZ, NY, NX) voxels of edge voxel_size [m]: voxel (k, j, i)
    is centred at ((i + 0.5) dx, (j + 0.5) dx, (k + 0.5) dx) and takes the label of the grain its
    centre lies inside, else the background label. uint8 when every label fits, else int32."""
    try:
        shape = tuple(operator.index(n) for n in shape)
    except TypeError:
        raise ParameterError("shape", shape, "three integers (NZ, NY, NX)")
    if len(shape) != 3 or min(shape) < 1:
        raise ParameterError("shape", shape, "three integers (NZ, NY, NX), each >= 1")
    dx = _positive("voxel_size", voxel_size)
    values = [background] + [g.label for g in grains]
    dtype = np.uint8 if 0 <= min(values) and max(values) <= 255 else np.int32
    labels = np.full(shape, background, dtype)
    axes = [(np.arange(n) + 0.5) * dx for n in shape[::-1]]  # voxel centres along x, y, z
    for grain in grains:
        box = []
        for c, n in zip(grain.centre, shape[::-1]):
            lo = max(0, math.ceil((c - grain.radius) / dx - 0.5))
            hi = min(n, math.floor((c + grain.radius) / dx - 0.5) + 1)
            box.append(slice(lo, hi))
        if any(s.start >= s.stop for s in box):
            continue
        x, y, z = ((a[s] - c) ** 2 for a, s, c in zip(axes, box, grain.centre))
        inside = (z[:, None, None] + y[None, :, None] + x[None, None, :]) < grain.radius**2
        labels[box[2], box[1], box[0]][inside] = grain.label
    return labels


def volume_fractions(labels: np.ndarray) -> dict[int, float]:
    """label -> fraction of the voxels [-], for the labels present."""
    counts = label_counts(labels)
    total = sum(counts.values())
    return {label: count / total for label, count in counts.items()}


def generate_cox_grains(edge: float, voxel_size: float, seed: int = 0, fractions: dict | None = None,
                        radius_range=(5.0e-6, 25.0e-6), background: int = 1, gap: float | None = None):
    """(grains, labels): a synthetic COx-like specimen, a cube of edge [m] in voxels of voxel_size
    [m] (edge a whole number of them). Defaults: COX_FRACTIONS (0.15 quartz, 0.15 calcite, 0.03
    pores) in a clay background (label 1), radii 5-25 um, and a gap [m] of sqrt(3) voxels: two
    grains one voxel apart can still own corner-touching voxels, which connected_bodies joins."""
    edge = _positive("edge", edge)
    dx = _positive("voxel_size", voxel_size)
    n = round(edge / dx)
    if n < 1 or abs(n * dx - edge) > 1e-9 * edge:
        raise ParameterError("voxel_size", voxel_size, f"a whole fraction of the edge {edge:g} m")
    fractions = dict(COX_FRACTIONS if fractions is None else fractions)
    if background in fractions:
        raise ParameterError("fractions", fractions, f"labels other than the background {background}")
    grains = random_grains(edge, fractions, radius_range, math.sqrt(3.0) * dx if gap is None else gap, seed)
    return grains, voxelise(grains, (n, n, n), dx, background)
