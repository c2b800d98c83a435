"""Boundary conditions as data on named particle groups, and their per-particle device form.

A scenario names groups of particles (index arrays) and puts conditions on them:

- :class:`PrescribedVelocity`: chosen axes move at a velocity [m/s], ramped from 0 by the
  half-cosine s(t) = (1 - cos(pi t / T)) / 2 over ``ramp_time`` T [s] (0: from the first step,
  the pulled bar's impulsive grips);
- :class:`PrescribedDisplacement`: chosen axes sit at ``u = s(t) U(X)``, U a function of the
  reference position [m], s the same half-cosine ramp (a far field imposed on a box's faces);
- :class:`Fixed`: zero displacement on chosen axes;
- :class:`NoDamage`: damage may not grow (the bar's grip zone).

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

    @property
    def constrained_members(self) -> np.ndarray:
        """Indices of the particles with at least one prescribed axis."""
        return np.flatnonzero(self.constraint).astype(np.int32)

    @property
    def axis_mask(self) -> np.ndarray:
        """(n, 3) float64, 1 on prescribed axes."""
        bits = np.array([VELOCITY_BIT | DISPLACEMENT_BIT]) << np.arange(3)
        return ((self.constraint[:, None] & bits[None, :]) != 0).astype(np.float64)


def compile_conditions(conditions, groups: dict[str, np.ndarray], reference_positions: np.ndarray) -> ConstraintArrays:
    """The per-particle arrays of a list of conditions on named groups."""
    n = reference_positions.shape[0]
    arrays = ConstraintArrays(np.zeros(n, np.int32), np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n, np.int32))
    for condition in conditions:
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
