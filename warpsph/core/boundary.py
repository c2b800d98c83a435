"""Boundary conditions as data on named particle groups, and their per-particle device form.

A scenario names groups of particles (index arrays) and puts conditions on them:

- :class:`PrescribedVelocity`: chosen axes move at a velocity [m/s], ramped from 0 by the
  half-cosine s(t) = (1 - cos(pi t / T)) / 2 over ``ramp_time`` T [s] (0: from the first step,
  the pulled bar's impulsive grips);
- :class:`PrescribedDisplacement`: chosen axes sit at ``u = s(t) U(X)``, U a function of the
  reference position [m], s the same half-cosine ramp (a far field imposed on a box's faces);
- :class:`Fixed`: zero displacement on chosen axes;
- :class:`NoDamage`: damage may not grow (the bar's grip zone);
- :class:`MirrorImage`: a group beyond a plane of particles is the mirror image of the particles
  on the plane's other side (kernels.mirror_grips): a specimen's grips, cut at their innermost
  layer.

A particle in no kinematic condition is free. :func:`compile_conditions` turns the list into the
arrays ``kernels.integration`` reads: one bit per prescribed axis, the amplitude per axis and the
ramp time per axis. Two conditions on one axis of one particle are an error, not an order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

AXES = "xyz"
VELOCITY_BIT = 1
"""Bit of a prescribed velocity along x (kernels.integration.VELOCITY_X); y, z the next two."""
DISPLACEMENT_BIT = 8
"""Bit of a prescribed displacement along x (kernels.integration.DISPLACEMENT_X); y, z the next two."""


class BoundaryError(ValueError):
    """Conditions that cannot hold together; the message is meant for the user as it is."""


def _axes(axes: str) -> list[int]:
    if not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
        raise BoundaryError(f"axes must be distinct letters of 'xyz' (got {axes!r})")
    return [AXES.index(a) for a in axes]


@dataclass(frozen=True)
class PrescribedVelocity:
    """Axes of a group moving at a prescribed velocity."""

    group: str
    velocity: tuple
    """(vx, vy, vz) [m/s]; None leaves that axis free."""
    ramp_time: float = 0.0
    """Time T over which the velocity rises from 0 by the half-cosine ramp [s]; 0: applied from the first step."""


@dataclass(frozen=True)
class PrescribedDisplacement:
    """Axes of a group held at a displacement that is a function of the reference position."""

    group: str
    displacement: Callable[[np.ndarray], np.ndarray]
    """U(X): reference positions (n, 3) [m] -> displacements (n, 3) [m] at full load."""
    axes: str = "xyz"
    ramp_time: float = 0.0
    """Time T over which the displacement rises from 0 to U by the half-cosine ramp [s]; 0: U from the first step."""


@dataclass(frozen=True)
class Fixed:
    """Axes of a group held at zero displacement."""

    group: str
    axes: str = "xyz"


@dataclass(frozen=True)
class NoDamage:
    """A group in which damage may not grow."""

    group: str


@dataclass(frozen=True)
class MirrorImage:
    """A group whose particles each mirror, in the plane through the particles of group ``plane``
    (one layer normal to an axis), the particle at their reflection (kernels.mirror_grips). The
    group keeps its other conditions for the reaction's bookkeeping; the mirror overwrites its
    motion after every step."""

    group: str
    plane: str
    axis: str
    """The axis the plane is normal to: "x", "y" or "z"."""


@dataclass
class MirrorArrays:
    """The ghosts of every MirrorImage condition with their partners and feet (int32 index
    arrays, one entry per ghost) and the axis each is mirrored along."""

    ghost: np.ndarray
    foot: np.ndarray
    partner: np.ndarray
    axis: np.ndarray

    @classmethod
    def empty(cls) -> "MirrorArrays":
        return cls(*(np.zeros(0, np.int32) for _ in range(4)))

    def __len__(self) -> int:
        return int(self.ghost.size)


def mirror_arrays(condition: MirrorImage, groups: dict, positions: np.ndarray,
                  owned: np.ndarray | None = None) -> MirrorArrays:
    """The partners and feet of a MirrorImage condition's ghosts, found on the particles' lattice:
    the plane group must lie in one plane normal to an axis, every ghost on one side of it, and
    each ghost needs a foot (the plane's particle with its lateral coordinates) and a partner (the
    particle at its reflection) that are not ghosts. ``owned`` (bool per particle): a rank's block
    of a decomposed body, whose own ghosts alone it mirrors, from its own partners and feet."""
    for name in (condition.group, condition.plane):
        if name not in groups:
            raise BoundaryError(f"condition MirrorImage names group {name!r}, which is not one of {sorted(groups)}")
    ghosts, plane = np.asarray(groups[condition.group], np.int64), np.asarray(groups[condition.plane], np.int64)
    axis = _axes(condition.axis)
    if len(axis) != 1:
        raise BoundaryError(f"MirrorImage of group {condition.group!r}: one axis (got {condition.axis!r})")
    axis = axis[0]
    if owned is not None:  # a rank's block mirrors its own ghosts only, and may hold none
        ghosts = ghosts[owned[ghosts]]
        if ghosts.size == 0:
            return MirrorArrays.empty()
    if plane.size == 0 or ghosts.size == 0:
        raise BoundaryError(f"MirrorImage of group {condition.group!r}: the group and its plane must not be empty")
    level = float(np.mean(positions[plane, axis]))
    if np.ptp(positions[plane, axis]) > 1e-6 * max(float(np.ptp(positions[:, axis])), 1e-30):
        raise BoundaryError(f"MirrorImage plane {condition.plane!r} is not one layer normal to {condition.axis}")
    side = np.sign(positions[ghosts, axis] - level)
    if np.any(side == 0) or np.ptp(side) != 0:
        raise BoundaryError(f"MirrorImage group {condition.group!r} must lie on one side of its plane")
    # a quarter of the nearest ghost's distance from the plane (a lattice spacing) keys the lattice
    cell = 0.25 * float(np.min(np.abs(positions[ghosts, axis] - level)))
    keys = {tuple(k): i for i, k in enumerate(np.rint(positions / cell).astype(np.int64))}
    is_ghost = np.zeros(positions.shape[0], bool)
    is_ghost[ghosts] = True
    feet, partners = np.empty(ghosts.size, np.int64), np.empty(ghosts.size, np.int64)
    for k, g in enumerate(ghosts):
        foot, image = positions[g].copy(), positions[g].copy()
        foot[axis], image[axis] = level, 2.0 * level - positions[g, axis]
        for out, where, what in ((feet, foot, "foot on the plane"), (partners, image, "partner at its reflection")):
            found = keys.get(tuple(np.rint(where / cell).astype(np.int64)))
            if found is None or is_ghost[found]:
                raise BoundaryError(f"particle {int(g)} of MirrorImage group {condition.group!r} has no {what}")
            if owned is not None and not owned[found]:
                raise BoundaryError(f"a rank's block holds a particle of MirrorImage group {condition.group!r} but "
                                    f"not its {what}: cut the body farther from the plane (fewer ranks along "
                                    f"axis {AXES[axis]})")
            out[k] = found
    return MirrorArrays(ghosts.astype(np.int32), feet.astype(np.int32), partners.astype(np.int32),
                        np.full(ghosts.size, axis, np.int32))


@dataclass
class ConstraintArrays:
    """Per-particle host arrays of the kinematic conditions and the damage-free zone."""

    constraint: np.ndarray
    """int32 bits: VELOCITY_BIT << axis, DISPLACEMENT_BIT << axis."""
    prescribed: np.ndarray
    """(n, 3) velocity [m/s] or displacement [m] amplitude per constrained axis."""
    ramp_time: np.ndarray
    """(n, 3) ramp time per constrained axis [s]."""
    damage_allowed: np.ndarray
    """int32, 0 in a NoDamage group."""
    mirror: MirrorArrays = None
    """The MirrorImage ghosts (none: empty)."""

    @property
    def constrained_members(self) -> np.ndarray:
        """Indices of the particles with at least one prescribed axis."""
        return np.flatnonzero(self.constraint).astype(np.int32)

    @property
    def axis_mask(self) -> np.ndarray:
        """(n, 3) float64, 1 on prescribed axes."""
        bits = np.array([VELOCITY_BIT | DISPLACEMENT_BIT]) << np.arange(3)
        return ((self.constraint[:, None] & bits[None, :]) != 0).astype(np.float64)


def grip_groups(layer: np.ndarray, layers: int, grip_layers: int) -> dict[str, np.ndarray]:
    """A specimen's grip groups from each particle's layer index along the loading axis (0 to
    ``layers`` - 1): grip_low and grip_high, the ``grip_layers`` layers at either end; their
    innermost layers grip_low_plane and grip_high_plane, the planes the specimen is cut and held
    at; and the layers beyond them, grip_low_ghosts and grip_high_ghosts, the mirror images."""
    layer = np.asarray(layer)
    low, high = grip_layers - 1, layers - grip_layers
    return {"grip_low": np.flatnonzero(layer <= low), "grip_high": np.flatnonzero(layer >= high),
            "grip_low_plane": np.flatnonzero(layer == low), "grip_high_plane": np.flatnonzero(layer == high),
            "grip_low_ghosts": np.flatnonzero(layer < low), "grip_high_ghosts": np.flatnonzero(layer > high)}


def compile_conditions(conditions, groups: dict[str, np.ndarray], reference_positions: np.ndarray,
                       owned: np.ndarray | None = None) -> ConstraintArrays:
    """The per-particle arrays of a list of conditions on named groups (``owned``: see
    :func:`mirror_arrays`)."""
    n = reference_positions.shape[0]
    arrays = ConstraintArrays(np.zeros(n, np.int32), np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n, np.int32),
                              MirrorArrays.empty())
    mirrors = [mirror_arrays(c, groups, reference_positions, owned) for c in conditions if isinstance(c, MirrorImage)]
    if mirrors:
        arrays.mirror = MirrorArrays(*(np.concatenate([getattr(m, f) for m in mirrors])
                                       for f in ("ghost", "foot", "partner", "axis")))
        if np.unique(arrays.mirror.ghost).size != arrays.mirror.ghost.size:
            raise BoundaryError("a particle is in two MirrorImage groups")
        if np.isin(arrays.mirror.partner, arrays.mirror.ghost).any() or np.isin(arrays.mirror.foot,
                                                                                 arrays.mirror.ghost).any():
            raise BoundaryError("a MirrorImage ghost is another one's partner or foot")
    for condition in conditions:
        if isinstance(condition, MirrorImage):
            continue
        if condition.group not in groups:
            raise BoundaryError(f"condition {type(condition).__name__} names group {condition.group!r}, "
                                f"which is not one of {sorted(groups)}")
        members = np.asarray(groups[condition.group], dtype=np.int64)
        if isinstance(condition, NoDamage):
            arrays.damage_allowed[members] = 0
            continue
        if isinstance(condition, PrescribedVelocity):
            axes = [a for a, v in enumerate(condition.velocity) if v is not None]
            bit, values = VELOCITY_BIT, np.broadcast_to([0.0 if v is None else float(v) for v in condition.velocity],
                                                        (members.size, 3))
        elif isinstance(condition, PrescribedDisplacement):
            axes = _axes(condition.axes)
            values = np.asarray(condition.displacement(reference_positions[members]), dtype=np.float64)
            if values.shape != (members.size, 3) or not np.isfinite(values).all():
                raise BoundaryError(f"the displacement of group {condition.group!r} must be finite, one 3-vector "
                                    f"per particle (got shape {values.shape})")
            bit = DISPLACEMENT_BIT
        elif isinstance(condition, Fixed):
            axes, bit, values = _axes(condition.axes), DISPLACEMENT_BIT, np.zeros((members.size, 3))
        else:
            raise BoundaryError(f"unknown boundary condition {condition!r}")
        ramp = float(getattr(condition, "ramp_time", 0.0))
        if not np.isfinite(ramp) or ramp < 0.0:
            raise BoundaryError(f"ramp_time of group {condition.group!r} must be a finite number >= 0 (got {ramp!r})")
        for a in axes:
            taken = (arrays.constraint[members] & ((VELOCITY_BIT | DISPLACEMENT_BIT) << a)) != 0
            if taken.any():
                raise BoundaryError(f"particle {int(members[np.argmax(taken)])} of group {condition.group!r} has "
                                    f"two conditions on axis {AXES[a]}")
            arrays.constraint[members] |= bit << a
            arrays.prescribed[members, a] = values[:, a]
            arrays.ramp_time[members, a] = ramp
    return arrays
