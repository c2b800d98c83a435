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

__all__ = ["COX_FRACTIONS", "COX_RADII", "Grain", "connected_bodies", "default_radius_range",
           "expected_volume_in_box", "generate_cox_grains", "grain_fractions", "random_grains", "volume_fractions",
           "voxelise"]

# Random sequential addition of equal spheres jams at a volume fraction of about 0.38 in 3D:
# a larger target would spend its attempts and fail (a spread of radii packs a little denser,
# the gap a little looser).
RSA_JAMMING = 0.38
# A grain that finds no room is dropped (its phase tops up later with others, which may be
# smaller); this many in a row mean the packing is jammed for every size still drawn.
MAX_DROPPED = 16
# Passes of random_grains after the first, each drawing its centres from the space still free. At
# 24^3 voxels, radii of 2-5 voxels, a sqrt(3)-voxel gap and the default fractions, 37 of seeds
# 0-199 pack in the plain pass and about 36% of free-space passes pack (those that jam fall about
# 0.01 short of 0.33); every seed packed within 12 passes, and 19 leave about 2e-4 of seeds unplaced.
FREE_SPACE_PASSES = 19
# A pass that jams this far short of the total (a fraction of the box) shows fractions beyond the
# geometry's jamming: no other pass would reach them (passes jam within about 0.03 of each other).
HOPELESS_SHORTFALL = 0.1
# Centres a free-space pass tries for a grain that must shrink to fit, besides the fine cells'.
SHRINK_DRAWS = 1024
COX_FRACTIONS = {2: 0.15, 3: 0.15, 0: 0.03}
"""The default volume fractions: quartz (2), calcite (3), pores (0) in a clay background (1)."""
COX_RADII = (5.0e-6, 25.0e-6)
"""The default grain radii [m] where the box and the voxels allow them (default_radius_range)."""
RADII_EDGE = 64.0e-6
"""The smallest box edge [m] whose default radii are COX_RADII as they are; in a smaller box they
shrink with the edge (the largest is at most 25/64 of it)."""
RADIUS_VOXELS = (2.5, 6.25)
"""The least default radii in voxels: the smallest grain spans the default kernel support (2.5
voxels), and the largest 2.5 times that, a spread whose small grains fill the large ones' gaps
(at 16^3 voxels, 2.5-6.25 voxels and a sqrt(3)-voxel gap pack COX_FRACTIONS for every seed)."""


@dataclass(frozen=True)
class Grain:
    """A spherical grain or pore."""

    centre: tuple[float, float, float]
    """Centre (x, y, z) [m]."""
    radius: float
    """Radius [m]."""
    label: int
    """Label of its voxels."""


def default_radius_range(edge: float, voxel_size: float) -> tuple[float, float]:
    """(r_min, r_max) [m] of the grains of a cube of edge [m] in voxels of voxel_size [m] when none
    are given: the largest COX_RADII's 25 um, or RADIUS_VOXELS' 6.25 voxels if more, but at most
    25/64 of the edge (25 um in a box of RADII_EDGE); the smallest a fifth of the largest (5 um
    beside 25), or 2.5 voxels if more, but at most the largest. A box under 64 um thus shrinks both
    with its edge, and coarse voxels widen both to resolve them; a grain is never below the
    default kernel support, 2.5 voxels, where the box allows."""
    edge, dx = _positive("edge", edge), _positive("voxel_size", voxel_size)
    r_max = min(COX_RADII[1] * (edge / RADII_EDGE), max(COX_RADII[1], RADIUS_VOXELS[1] * dx))
    r_min = min(r_max, max(r_max * COX_RADII[0] / COX_RADII[1], RADIUS_VOXELS[0] * dx))
    return r_min, r_max


def expected_volume_in_box(radius, edge: float):
    """Mean volume [m^3] of a sphere of radius r <= edge inside a cube of that edge, its centre
    uniform in the cube: the integral over the ball of prod_i (1 - |u_i| / L)."""
    r, L = np.asarray(radius, float), edge
    return 4.0 / 3.0 * math.pi * r**3 - 1.5 * math.pi * r**4 / L + 1.6 * r**5 / L**2 - r**6 / (6.0 * L**3)


def _volume_in_box(centre: np.ndarray, radius: float, edge: float, n: int = 64) -> float:
    """Volume [m^3] of a grain inside the box: exact when whole; when cut, the integral over x and
    z (n midpoints each, over the grain's span inside the box) of the length of its chord along y
    inside the box, exact for each chord (within 5e-4 of the grain's volume at n = 64)."""
    if np.all(centre - radius >= 0.0) and np.all(centre + radius <= edge):
        return 4.0 / 3.0 * math.pi * radius**3
    spans = []
    for c in (centre[0], centre[2]):
        lo, hi = max(0.0, c - radius), min(edge, c + radius)
        spans.append((lo + (np.arange(n) + 0.5) * ((hi - lo) / n), (hi - lo) / n))
    (x, hx), (z, hz) = spans
    half = np.sqrt(np.maximum(radius**2 - (x[:, None] - centre[0]) ** 2 - (z[None, :] - centre[2]) ** 2, 0.0))
    chord = np.clip(centre[1] + half, 0.0, edge) - np.clip(centre[1] - half, 0.0, edge)
    return float(chord.sum() * hx * hz)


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
    a smallest grain of its target.

    Where that jams (a gap wide beside the grains excludes far more than their volume, and a
    small box holds few grains), up to ``FREE_SPACE_PASSES`` more passes start afresh, each from
    its own stream of the seed: their centres are drawn uniformly from the space where each
    grain still fits (the fine cells of :class:`_Packing` whose room allows it, each candidate
    checked exactly), and a grain that fits nowhere at its radius shrinks to the largest radius,
    not below radius_range's smallest, that fits somewhere.
    Each phase still ends within half a smallest grain of its target. Reproducible from seed
    (an integer >= 0).
    ParameterError ``fractions[LABEL]`` names a phase that no pass reached (lower the fractions,
    widen the radii or narrow the gap)."""
    edge = _positive("edge", edge)
    gap = float(gap)
    if not (math.isfinite(gap) and gap >= 0.0):
        raise ParameterError("gap", gap, "a finite number >= 0 [m]")
    r_min, r_max = _radius_range(radius_range, edge)
    targets = _targets(fractions, edge)
    if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
        raise ParameterError("attempts", attempts, "an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    best = None
    for sequence in range(1 + FREE_SPACE_PASSES):
        rng = np.random.default_rng(seed if sequence == 0 else (int(seed), sequence))
        try:
            return _add_grains(edge, targets, r_min, r_max, gap, rng, attempts, free_space=sequence > 0)
        except _Jammed as jam:
            if best is None or jam.shortfall < best.shortfall:
                best = jam
            if best.shortfall > HOPELESS_SHORTFALL * edge**3:
                break
    label, passes = best.label, sequence + 1
    raise ParameterError(f"fractions[{label}]", targets[label] / edge**3,
                         f"reachable by random sequential addition of radii {r_min:.4g} to {r_max:.4g} m with a gap of "
                         f"{gap:.4g} m in a box of {edge:.4g} m (the closest of {passes} pass{'es' * (passes > 1)} "
                         f"from seed {seed} jammed with {best.reached / edge**3:.4f} of label {label}'s "
                         f"{targets[label] / edge**3:g} and {best.total / edge**3:.4f} of "
                         f"{sum(targets.values()) / edge**3:g} in all)")


class _Jammed(Exception):
    """A pass of random sequential addition that found no room for a phase's next grains."""

    def __init__(self, label: int, reached: dict, targets: dict):
        self.label, self.reached = label, reached[label]
        self.total = sum(reached.values())
        self.shortfall = sum(targets.values()) - self.total


def _add_grains(edge, targets, r_min, r_max, gap, rng, attempts, free_space: bool) -> list[Grain]:
    """One pass of random_grains' addition; _Jammed where MAX_DROPPED grains in a row find no room."""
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

    packing = _Packing(edge, r_min, r_max, gap, free_space)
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
        if free_space:
            centre, radius = packing.place_in_free_space(rng, radius, attempts)
        else:
            centre = packing.place(rng, radius, attempts)
        if centre is None:
            if queue_position > drawn_count:
                top_up_max = radius  # near jamming, only grains smaller than a dropped one still fit
            dropped += 1
            # a free-space pass has already tried every radius down to the smallest
            if dropped > MAX_DROPPED or free_space:
                raise _Jammed(label, reached, targets)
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
    exactly. The result is the same as checking every candidate exactly.

    With ``free_space`` the fine grid holds instead, for each fine cell, an upper bound of the
    radius a centre in it could take (``room``: min over grains of the distance from the cell's
    centre, plus half its diagonal, less r_i + gap; at most r_max), for place_in_free_space."""

    def __init__(self, edge: float, r_min: float, r_max: float, gap: float, free_space: bool = False):
        self.edge, self.r_min, self.r_max, self.gap = edge, r_min, r_max, gap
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
        # half the smallest radius resolves the free space; 256 a side caps the grid at 16 MB. The
        # room bounds take a quarter (fewer cells hold only a little room), 128 a side (16 MB)
        self.fine = min(128, math.ceil(edge / (0.25 * r_min))) if free_space else \
            min(256, math.ceil(edge / (0.5 * r_min)))
        self.h = edge / self.fine
        self.excluded = None if free_space else np.zeros((self.fine,) * 3, bool)
        self.room = np.full((self.fine,) * 3, r_max) if free_space else None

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

    def _near(self, candidates: np.ndarray) -> np.ndarray:
        """Slots of the grains that can bind each candidate centre (those of the adjacent cells, or
        all while they are fewer): grains beyond are farther than 2 r_max + gap."""
        count = len(candidates)
        if self.size <= self.offsets.size * self.members.shape[1]:
            return np.broadcast_to(np.arange(self.size), (count, self.size))
        return self.members[self._cells(candidates)[:, None] + self.offsets[None, :]].reshape(count, -1)

    def _room(self, candidates: np.ndarray) -> np.ndarray:
        """The largest radius each candidate centre holds, at most r_max."""
        near = self._near(candidates)
        distance = np.sqrt(((candidates[:, None, :] - self.centres[near]) ** 2).sum(axis=2))
        return np.minimum((distance - self.radii[near] - self.gap).min(axis=1), self.r_max)

    def place_in_free_space(self, rng, radius: float, attempts: int):
        """(centre, radius): a centre uniform in the space where a grain of this radius fits, drawn
        from the fine cells whose room bound allows it, with at most ``attempts`` exact checks.
        Where none fits, the grain shrinks to fit: the centre of the largest room >= r_min among
        the centres of the cells whose bound is within half a diagonal of the largest (the only
        ones that can beat the best cell's centre) and SHRINK_DRAWS points drawn in them, with
        that room (less a rounding margin) as its radius. (None, radius) where no centre holds
        r_min."""
        room = self.room.ravel()
        cells = np.flatnonzero(room >= radius)
        tried, batch = 0, 64
        while tried < attempts and cells.size:
            count = min(batch, attempts - tried)
            tried += count
            batch = min(2 * batch, 4096)
            corner = np.stack(np.unravel_index(cells[rng.integers(0, cells.size, count)], self.room.shape), axis=1)
            candidates = np.minimum((corner + rng.uniform(0.0, 1.0, (count, 3))) * self.h, self.edge)
            near = self._near(candidates)
            d2 = ((candidates[:, None, :] - self.centres[near]) ** 2).sum(axis=2)
            fits = np.all(d2 >= (self.radii[near] + radius + self.gap) ** 2, axis=1)
            if fits.any():
                return candidates[np.argmax(fits)], radius
        top = float(room.max())
        half_diagonal = 0.5 * math.sqrt(3.0) * self.h
        cells = np.flatnonzero(room >= max(self.r_min, top - half_diagonal))
        if cells.size == 0:
            return None, radius
        if cells.size > SHRINK_DRAWS:
            cells = cells[rng.choice(cells.size, SHRINK_DRAWS, replace=False)]
        corner = np.stack(np.unravel_index(cells, self.room.shape), axis=1).astype(float)
        drawn = corner[rng.integers(0, len(corner), SHRINK_DRAWS)] + rng.uniform(0.0, 1.0, (SHRINK_DRAWS, 3))
        candidates = np.minimum(np.concatenate([corner + 0.5, drawn]) * self.h, self.edge)
        held = self._room(candidates)
        k = int(np.argmax(held))
        shrunk = float(held[k]) * (1.0 - 1e-9)
        return (candidates[k], shrunk) if shrunk >= self.r_min else (None, radius)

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
        half_diagonal = 0.5 * math.sqrt(3.0) * self.h * (1.0 + 1e-9)  # the factor keeps rounding on the safe side
        if self.room is not None:
            # the bound of cells within reach of r_max (farther ones keep r_max); the factor keeps
            # rounding on the safe side
            reach = radius + self.gap + self.r_max + half_diagonal
            lo, hi, x, y, z = self._box(centre, reach)
            bound = np.sqrt(x[:, None, None] + y[None, :, None] + z[None, None, :]) * (1.0 + 1e-12) \
                + half_diagonal - radius - self.gap
            block = self.room[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
            np.minimum(block, bound, out=block)
            return
        # a fine cell is excluded when its farthest corner is inside the exclusion sphere
        reach = radius + self.r_min + self.gap - half_diagonal
        if reach <= 0.0:
            return
        lo, hi, x, y, z = self._box(centre, reach)
        inside = (x[:, None, None] + y[None, :, None] + z[None, None, :]) < reach**2
        self.excluded[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= inside

    def _box(self, centre: np.ndarray, reach: float):
        """The fine cells within reach of centre along each axis (lo, hi) and their centres'
        squared distances from it along x, y, z."""
        lo = np.maximum(0, np.floor((centre - reach) / self.h).astype(np.int64))
        hi = np.minimum(self.fine, np.ceil((centre + reach) / self.h).astype(np.int64) + 1)
        x, y, z = (((np.arange(a, b) + 0.5) * self.h - c) ** 2 for a, b, c in zip(lo, hi, centre))
        return lo, hi, x, y, z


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


def grain_fractions(grains, edge: float) -> dict[int, float]:
    """label -> in-box volume of its grains over the box's, [0, edge]^3 [m] [-]: the fractions
    random_grains reaches, before any voxelisation (a whole grain's volume exactly, a cut one's
    as random_grains counts it, within 5e-4 of its volume)."""
    edge = _positive("edge", edge)
    out: dict[int, float] = {}
    for grain in grains:
        volume = _volume_in_box(np.asarray(grain.centre, float), grain.radius, edge)
        out[grain.label] = out.get(grain.label, 0.0) + volume / edge**3
    return out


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
                        radius_range=None, background: int = 1, gap: float | None = None):
    """(grains, labels): a synthetic COx-like specimen, a cube of edge [m] in voxels of voxel_size
    [m] (edge a whole number of them). Defaults: COX_FRACTIONS (0.15 quartz, 0.15 calcite, 0.03
    pores) in a clay background (label 1), the radii of default_radius_range (5-25 um in a box of
    64 um or more), and a gap [m] of sqrt(3) voxels: two grains one voxel apart can still own
    corner-touching voxels, which connected_bodies joins."""
    edge = _positive("edge", edge)
    dx = _positive("voxel_size", voxel_size)
    n = round(edge / dx)
    if n < 1 or abs(n * dx - edge) > 1e-9 * edge:
        raise ParameterError("voxel_size", voxel_size, f"a whole fraction of the edge {edge:g} m")
    fractions = dict(COX_FRACTIONS if fractions is None else fractions)
    if background in fractions:
        raise ParameterError("fractions", fractions, f"labels other than the background {background}")
    if radius_range is None:
        radius_range = default_radius_range(edge, dx)
    grains = random_grains(edge, fractions, radius_range, math.sqrt(3.0) * dx if gap is None else gap, seed)
    return grains, voxelise(grains, (n, n, n), dx, background)
