"""Rigid bodies on a device: which particles each body holds, its mass, centre and inertia, and
one step of their motion (kernels.bodies).

A problem's ``body_id`` gives each particle of a rigid material its body (0, 1, ...; -1 for a
deformable particle). The host sorts the rigid particles by body (by index within one), cuts each
body's list into chunks of at most BODY_CHUNK entries and computes the constants; the device sums
the chunks, then each body's chunks, in that fixed order.
"""

from __future__ import annotations

import numpy as np
import warp as wp

import warpsph.kernels.bodies as body_kernels

BODY_CHUNK = 256
"""Particles one thread sums for a body's force and torque: a few hundred keeps the chunk sums
short and the per-body pass to a handful of entries even for a grain of 10^5 particles."""


def interface_distances(phase: np.ndarray, positions: np.ndarray, spacing: float, reach: float) -> np.ndarray:
    """Each particle's distance [m] to the nearest interface between phases, the boundary between
    the cubes of side ``spacing`` that the particles stand for (docs/theory_specimens.md, 'Where
    the interface lies'): the distance from its centre to the nearest cube of a particle of
    another ``phase`` (one label for every rigid particle, one per deformable material: see
    :func:`interface_phases`), searched within ``reach`` [m] (the support radius: a pair of two
    phases is never farther apart), ``reach`` where there is none. float32, as the device holds
    it. A particle near two other phases takes the nearer one's distance for both.

    Found on the host in float64 over the whole body, so that a decomposed run's blocks take the
    same values as one domain: particles are binned in cells of edge ``reach``, and each phase's
    particles are compared with the others' in the 27 cells around them."""
    positions = np.asarray(positions, np.float64)
    phase = np.asarray(phase)
    distance = np.full(positions.shape[0], reach, np.float64)
    labels = np.unique(phase)
    if labels.size < 2:
        return distance.astype(np.float32)
    cells = np.floor((positions - positions.min(axis=0)) / reach).astype(np.int64)
    span = cells.max(axis=0) + 3  # room for the offsets of -1 and +1 along each axis

    def keys(c):
        return ((c[:, 0] + 1) * span[1] + (c[:, 1] + 1)) * span[2] + (c[:, 2] + 1)

    for label in labels:
        mine, theirs = np.flatnonzero(phase == label), np.flatnonzero(phase != label)
        order = theirs[np.argsort(keys(cells[theirs]), kind="stable")]
        sorted_keys = keys(cells[order])
        for offset in np.ndindex(3, 3, 3):
            wanted = keys(cells[mine] + (np.array(offset) - 1))
            start = np.searchsorted(sorted_keys, wanted, side="left")
            count = np.searchsorted(sorted_keys, wanted, side="right") - start
            has = count > 0
            if not has.any():
                continue
            query = np.repeat(mine[has], count[has])
            first = np.repeat(start[has] - np.cumsum(count[has]) + count[has], count[has])
            partner = order[first + np.arange(query.size)]
            gap = np.maximum(np.abs(positions[partner] - positions[query]) - 0.5 * spacing, 0.0)
            np.minimum.at(distance, query, np.sqrt((gap * gap).sum(axis=1)))
    return np.minimum(distance, reach).astype(np.float32)


def interface_phases(body_id: np.ndarray, material_id: np.ndarray) -> np.ndarray:
    """The phase of each particle for :func:`interface_distances`: -1 for a rigid one (bodies
    never touch: no interface lies between two of them), its material's row for a deformable one."""
    body_id = np.asarray(body_id)
    return np.where(body_id >= 0, -1, np.asarray(material_id)).astype(np.int64)


def body_constants(body_id: np.ndarray, masses: np.ndarray, positions: np.ndarray, spacing: float) -> dict:
    """Mass M [kg], centre of mass X_b [m] and inertia tensor about it [kg m^2] of each body, in
    float64 from the float32 values the device holds. The inertia is that of the particles as
    point masses plus each one's own as a cube of side ``spacing`` [m] (m dx^2 / 6 on the diagonal)."""
    count = int(body_id.max()) + 1 if body_id.size and body_id.max() >= 0 else 0
    rigid = np.flatnonzero(body_id >= 0)
    b = body_id[rigid]
    m = np.asarray(masses, np.float32).astype(np.float64)[rigid]
    x = np.asarray(positions, np.float32).astype(np.float64)[rigid]

    def per_body(values):
        return np.bincount(b, weights=values, minlength=count)

    mass = per_body(m)
    centre = np.stack([per_body(m * x[:, a]) for a in range(3)], axis=1) / mass[:, None] if count else np.zeros((0, 3))
    centre = centre.astype(np.float32).astype(np.float64)  # the device's X_b, so r0 is what it uses
    r0 = x - centre[b]
    inertia = np.zeros((count, 3, 3))
    own = per_body(m * (np.einsum("ia,ia->i", r0, r0) + spacing**2 / 6.0))
    for a in range(3):
        for c in range(3):
            inertia[:, a, c] = (own if a == c else 0.0) - per_body(m * r0[:, a] * r0[:, c])
    return {"count": count, "mass": mass, "centre": centre, "inertia": inertia}


class RigidBodies:
    """The rigid bodies of a model: their constants and work arrays on the device."""

    def __init__(self, body_id: np.ndarray, masses: np.ndarray, positions: np.ndarray, spacing: float, device,
                 interface_distance: np.ndarray, constants: dict | None = None,
                 contributing: np.ndarray | None = None):
        """``interface_distance``: :func:`interface_distances` of the particles [m]; ``constants``: :func:`body_constants` of the whole body where these particles are one
        rank's block of it (default: these particles' own); ``contributing``: the particles whose
        accelerations give their bodies force and torque, a rank's own and not its ghosts
        (default: all)."""
        body_id = np.asarray(body_id, np.int32)
        constants = body_constants(body_id, masses, positions, spacing) if constants is None else constants
        self.count = constants["count"]
        self.device = device
        self.host_body_id = body_id
        self.mass, self.centre, self.inertia = constants["mass"], constants["centre"], constants["inertia"]
        self.reduce = None
        """A decomposed run's ``reduce(force, torque)``: adds the ranks' sums of their own particles
        (float64 device arrays, one row a body) in rank order, in place, so that every rank moves
        every body alike; None in one domain."""
        rigid = np.flatnonzero(body_id >= 0)
        if contributing is not None:
            rigid = rigid[np.asarray(contributing, bool)[rigid]]
        members = rigid[np.argsort(body_id[rigid], kind="stable")]
        sizes = np.bincount(body_id[rigid], minlength=self.count)
        chunks_per_body = -(-sizes // BODY_CHUNK)
        body_chunk_start = np.concatenate([[0], np.cumsum(chunks_per_body)]).astype(np.int32)
        body_start = np.concatenate([[0], np.cumsum(sizes)])
        chunk_start = [body_start[b] + k * BODY_CHUNK for b in range(self.count) for k in range(chunks_per_body[b])]
        chunk_start.append(len(members))
        chunk_body = np.repeat(np.arange(self.count), chunks_per_body).astype(np.int32)
        self.chunks = int(chunk_body.size)

        def array(values, dtype, host):
            return wp.array(np.asarray(values, host), dtype=dtype, device=device)

        self.body_id = array(body_id, wp.int32, np.int32)
        self.interface_distance = array(interface_distance, wp.float32, np.float32)
        """Each particle's distance to the nearest interface between phases [m] (:func:`interface_distances`):
        a rigid body and the matrix, or two deformable materials."""
        self.members = array(members, wp.int32, np.int32)
        self.chunk_start = array(chunk_start, wp.int32, np.int32)
        self.chunk_body = array(chunk_body, wp.int32, np.int32)
        self.body_chunk_start = array(body_chunk_start, wp.int32, np.int32)
        self.reference_centre = array(self.centre.reshape(-1, 3), wp.vec3, np.float32)
        self.body_mass = array(self.mass, wp.float64, np.float64)
        self.body_inertia = array(self.inertia.reshape(-1, 3, 3), wp.mat33d, np.float64)
        self.chunk_force = wp.zeros(self.chunks, dtype=wp.vec3d, device=device)
        self.chunk_torque = wp.zeros(self.chunks, dtype=wp.vec3d, device=device)
        self.force = wp.zeros(self.count, dtype=wp.vec3d, device=device)
        """Each body's force from the last step [N] (float64)."""
        self.torque = wp.zeros(self.count, dtype=wp.vec3d, device=device)
        """Each body's torque about its centre from the last step [N m] (float64)."""

    def motion_arrays(self) -> dict:
        """A body motion at rest: translation, velocity, rotation (identity), angular velocity."""
        n, device = self.count, self.device
        rotation = np.tile(np.array([0.0, 0.0, 0.0, 1.0], np.float32), (n, 1))
        return {"body_translation": wp.zeros(n, dtype=wp.vec3, device=device),
                "body_velocity": wp.zeros(n, dtype=wp.vec3, device=device),
                "body_rotation": wp.array(rotation, dtype=wp.quat, device=device),
                "body_angular_velocity": wp.zeros(n, dtype=wp.vec3, device=device)}

    def advance(self, model, state_in, state_out, acceleration: wp.array, dt: float) -> None:
        """Each body's force and torque from the accelerations of its particles, and its motion
        over dt [s] into state_out's body arrays."""
        if self.count == 0:
            return
        wp.launch(body_kernels.sum_body_chunks, dim=self.chunks, device=self.device,
                  inputs=[self.chunk_start, self.chunk_body, self.members, model.reference_positions,
                          state_in.displacements, model.masses, acceleration, self.reference_centre,
                          state_in.body_translation],
                  outputs=[self.chunk_force, self.chunk_torque])
        wp.launch(body_kernels.sum_bodies, dim=self.count, device=self.device,
                  inputs=[self.body_chunk_start, self.chunk_force, self.chunk_torque],
                  outputs=[self.force, self.torque])
        if self.reduce is not None:
            self.reduce(self.force, self.torque)
        wp.launch(body_kernels.advance_bodies, dim=self.count, device=self.device,
                  inputs=[self.force, self.torque, self.body_mass, self.body_inertia, state_in.body_translation,
                          state_in.body_velocity, state_in.body_rotation, state_in.body_angular_velocity, dt,
                          model.damping],
                  outputs=[state_out.body_translation, state_out.body_velocity, state_out.body_rotation,
                           state_out.body_angular_velocity])

    def integration_inputs(self, state_out) -> list:
        """The integration kernel's body arguments: the body of each particle, the reference
        centres and the new motion."""
        return [self.body_id, self.reference_centre, state_out.body_translation, state_out.body_velocity,
                state_out.body_rotation, state_out.body_angular_velocity]

    def summary(self, state) -> dict:
        """Rigid-body motion for a response row: the largest translation [m] and rotation angle
        [rad] of any body (0 without bodies)."""
        if self.count == 0:
            return {"max_translation": 0.0, "max_rotation": 0.0}
        d = state.body_translation.numpy().astype(np.float64)
        q = state.body_rotation.numpy().astype(np.float64)
        angle = 2.0 * np.arctan2(np.linalg.norm(q[:, :3], axis=1), np.abs(q[:, 3]))
        return {"max_translation": float(np.linalg.norm(d, axis=1).max()), "max_rotation": float(angle.max())}
