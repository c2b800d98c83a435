"""Domain decomposition of a body of particles over ranks: recursive coordinate
bisection by particle count, and each rank's ghosts.

:func:`bisect` cuts the body in 3D, the longest extent of each part first, at the particle count
that splits the ranks in proportion, so that a porous region (fewer particles per volume) gets
a larger block rather than fewer particles. Ties in a coordinate go by particle index, so the
cut is the same on every rank and every run.

:func:`decompose` adds, for each rank, the particles of the other ranks within the halo width
(the support plus the neighbour table's skin: everything a rank's passes read of its
neighbours until the next refill) and the lists by which ranks exchange them: rank r's local
arrays hold its own particles and its ghosts together in ascending global order (RankLayout).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warpsph.io.params import ParameterError


def bisect(positions: np.ndarray, ranks: int) -> np.ndarray:
    """The owning rank of each particle [int32], ranks >= 1 blocks of near-equal counts."""
    positions = np.asarray(positions, np.float64)
    n = positions.shape[0]
    if not isinstance(ranks, (int, np.integer)) or not 1 <= ranks <= max(n, 1):
        raise ParameterError("ranks", ranks, f"an integer in [1, {n}] (the particle count)")
    owner = np.empty(n, np.int32)
    stack = [(np.arange(n), 0, int(ranks))]
    while stack:
        members, first, count = stack.pop()
        if count == 1:
            owner[members] = first
            continue
        part = positions[members]
        axis = int(np.argmax(part.max(axis=0) - part.min(axis=0)))
        order = members[np.lexsort((members, part[:, axis]))]
        left = count // 2
        cut = int(round(order.size * left / count))
        stack.append((order[:cut], first, left))
        stack.append((order[cut:], first + left, count - left))
    return owner


@dataclass
class RankLayout:
    """One rank's particles, its own and its ghosts, held in ascending global order: a rank's hash
    grid then lists each neighbourhood in the order one domain's does, so a decomposed run adds
    its neighbours' terms in the same order."""

    rank: int
    owned: np.ndarray
    """Global indices of the rank's own particles, ascending."""
    ghosts: np.ndarray
    """Global indices of its ghosts, ascending."""
    receive: dict
    """Owner rank -> local slots of the ghosts that rank sends, in the order it sends them."""
    send: dict
    """Rank -> local slots of the own particles that rank holds as ghosts, in its order."""

    @property
    def local(self) -> np.ndarray:
        """Global index of each local slot."""
        return np.union1d(self.owned, self.ghosts)

    @property
    def owned_slots(self) -> np.ndarray:
        """Local slots of the rank's own particles."""
        return np.searchsorted(self.local, self.owned)


def ghost_flags(positions: np.ndarray, owner: np.ndarray, rank: int, halo: float, device="cpu") -> np.ndarray:
    """1 for the particles of other ranks within halo [m] of one of rank's (kernels.decomposition)."""
    import warp as wp

    import warpsph.kernels.decomposition as kernels

    x = wp.array(np.asarray(positions, np.float32), dtype=wp.vec3, device=device)
    lower, upper = np.min(positions, axis=0), np.max(positions, axis=0)
    dims = [int(min(128, max(1, np.ceil((upper[k] - lower[k]) / halo) + 1))) for k in range(3)]
    grid = wp.HashGrid(*dims, device=device)
    grid.build(x, float(halo))
    flags = wp.zeros(x.shape[0], dtype=wp.int32, device=device)
    wp.launch(kernels.mark_ghosts, dim=x.shape[0], device=device,
              inputs=[grid.id, x, wp.array(np.asarray(owner, np.int32), dtype=wp.int32, device=device), int(rank),
                      float(halo)], outputs=[flags])
    return flags.numpy()


def decompose(positions: np.ndarray, ranks: int, halo: float, device="cpu") -> list[RankLayout]:
    """Every rank's layout for ``ranks`` blocks of ``positions`` [m] and a halo width [m]."""
    if not halo > 0.0:
        raise ParameterError("halo", halo, "a positive width [m]")
    owner = bisect(positions, ranks)
    flags = {r: ghost_flags(positions, owner, r, halo, device) for r in range(ranks)}
    layouts = []
    for r in range(ranks):
        ghosts = np.flatnonzero(flags[r])
        local = np.union1d(np.flatnonzero(owner == r), ghosts)
        receive = {int(source): np.searchsorted(local, ghosts[owner[ghosts] == source])
                   for source in np.unique(owner[ghosts])}
        layouts.append(RankLayout(r, np.flatnonzero(owner == r), ghosts, receive, {}))
    for layout in layouts:
        local = layout.local
        for other in layouts:
            if layout.rank in other.receive:
                wanted = other.local[other.receive[layout.rank]]
                layout.send[other.rank] = np.searchsorted(local, wanted)
    return layouts
