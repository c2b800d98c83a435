"""A finite-element reference, independent of warpsph, for the apparent Young's modulus of a voxel
specimen: small-strain linear elasticity on trilinear hexahedra (scikit-fem's MeshHex and
ElementVector(ElementHex1())), each voxel split into s^3 elements, on exactly its voxels.

The load is warpsph's grips: the axial displacement -+delta/2 on two planes normal to the axis
through the centres of the innermost grip layers (nodes for an even s), free across. Readings of
the grip material outside the planes: "kept" (it stays, and moves axially with its plane, as
warpsph's grip particles all do), "attached" (it stays, held only at the plane) and "cut" (the
mesh ends at the planes: exact uniaxial stress in a homogeneous box). The material held outside
the planes restrains the Poisson contraction there, so kept > attached > cut. E_app = (the high
grip's axial reaction / the box's full cross-section) / (delta / the planes' separation).

Rigid voxels are exactly rigid: the nodes of one body move as c + theta x (x - x_body), and
their elements, which store no energy, are left out (a stiff elastic stand-in would err by about
E_matrix / E_stiff and ruin the conditioning). Pores are absent elements; pieces the planes do
not reach carry no load and are dropped. The rigid motions the planes leave (two translations
across, the rotation about the axis) are removed by three fixed displacements on the low plane,
whose reactions are zero by equilibrium (every load is axial): nothing restrains the contraction.

Cost: about 1 GB of stiffness per million unknowns (20^3 voxels at s = 4: 1.5 million, ~30 s and
3.7 GB peak on 2 cores), solved by multigrid-preconditioned CG above DIRECT_LIMIT. Units SI.
"""

from __future__ import annotations

import itertools
import json
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu, spsolve

DIRECT_LIMIT = 5_000  # unknowns up to which SuperLU is used: beyond, the multigrid CG is faster in 3D
COARSEST = 3_000  # unknowns of the multigrid's coarsest level, solved by SuperLU
MAX_UNKNOWNS = 4_000_000  # refused above: the stiffness and its reduction would take over 8 GB
READINGS = ("kept", "attached", "cut")
STRAIN = 1e-3  # the nominal strain delta / separation [-] the planes impose; the problem is linear
# warpsph's default phase table (COX_PHASES) as the file that warpsph's tests keep equal to it
DEFAULT_PHASES = Path(__file__).resolve().parents[1] / "docs" / "examples" / "cox_phases.toml"


@dataclass
class VoxelModel:
    """Voxels indexed (i, j, k) along (x, y, z), the low corner of voxel (0, 0, 0) at the origin:
    ``youngs`` [Pa] (0 for a pore; not read where body >= 0) and ``poisson`` [-] per voxel, the
    rigid ``body`` of each voxel (-1 for none), the voxel edge ``dx`` [m] and the ``grip_layers``
    at each face normal to the axis (the planes go through the innermost ones' centres)."""

    youngs: np.ndarray
    poisson: np.ndarray
    body: np.ndarray
    dx: float
    grip_layers: int = 1

    @classmethod
    def of(cls, youngs, poisson, dx: float, body=None, grip_layers: int = 1) -> "VoxelModel":
        """A model from a per-voxel modulus [Pa] and a per-voxel or single Poisson's ratio [-]."""
        youngs = np.asarray(youngs, np.float64)
        body = np.full(youngs.shape, -1) if body is None else np.asarray(body, int)
        return cls(youngs, np.broadcast_to(np.asarray(poisson, np.float64), youngs.shape), body, dx, grip_layers)

    def grip_planes(self, axis: int) -> tuple[float, float]:
        """The planes through the innermost grip layers' centres, in voxels from the low face."""
        return self.grip_layers - 0.5, self.youngs.shape[axis] - self.grip_layers + 0.5


@lru_cache(maxsize=None)
def unit_element_matrices(corners: tuple) -> tuple[np.ndarray, np.ndarray]:
    """(A, B): the 24 x 24 stiffness of a unit cube whose nodes are at ``corners`` (a mesh's local
    order), dofs 3 node + component, for Lame constants (1, 0) and (0, 1); an element of edge h
    and constants (lam, mu) has h (lam A + mu B)."""
    from skfem import Basis, ElementHex1, ElementVector, MeshHex, asm
    from skfem.models.elasticity import linear_elasticity

    basis = Basis(MeshHex(np.array(corners, float).T, np.arange(8)[:, None]), ElementVector(ElementHex1()))
    order = np.ix_(basis.element_dofs[:, 0], basis.element_dofs[:, 0])
    return tuple(asm(linear_elasticity(*unit), basis).toarray()[order] for unit in ((1.0, 0.0), (0.0, 1.0)))


def lame(youngs, poisson):
    """(lambda, mu) [Pa] of Young's modulus [Pa] and Poisson's ratio [-]."""
    return youngs * poisson / ((1 + poisson) * (1 - 2 * poisson)), youngs / (2 * (1 + poisson))


def assemble(model: VoxelModel, mesh, s: int, chunk=40_000):
    """The stiffness (CSR) of a mesh of the model's voxels at s elements per voxel edge, with each
    voxel's Lame constants, in chunks so that the element entries never sit in memory at once."""
    h, n = model.dx / s, 3 * mesh.p.shape[1]
    voxel = tuple(np.floor(mesh.p[:, mesh.t].mean(axis=1) / model.dx).astype(int))
    lam, mu = lame(model.youngs[voxel] * h, model.poisson[voxel])
    # init_tensor's elements are translates of one, so one element matrix serves them all
    a, b = unit_element_matrices(tuple(map(tuple, np.rint((mesh.p[:, mesh.t[:, 0]].T - mesh.p[:, mesh.t[0, 0]]) / h))))
    dofs, total = (3 * mesh.t.T[:, :, None] + np.arange(3)).reshape(-1, 24), sparse.csr_matrix((n, n))
    for start in range(0, len(dofs), chunk):
        d, part = dofs[start:start + chunk], slice(start, start + chunk)
        data = lam[part, None, None] * a + mu[part, None, None] * b
        rows, cols = np.repeat(d, 24, axis=1), np.tile(d, (1, 24))
        total = total + sparse.csr_matrix((data.ravel(), (rows.ravel(), cols.ravel())), shape=(n, n))
    return total


def node_bodies(index: np.ndarray, body: np.ndarray, s: int) -> np.ndarray:
    """The rigid body each node (fine grid index, (n, 3)) touches, -1 if none; a node on two bodies
    is refused (they would have to be one)."""
    shape = np.array(body.shape)
    sides = [np.clip(np.stack([index // s, (index - 1) // s]), 0, shape - 1)[:, :, a] for a in range(3)]
    touched = np.stack([body[sides[0][p], sides[1][q], sides[2][r]] for p, q, r in itertools.product((0, 1), repeat=3)])
    low, high = np.where(touched >= 0, touched, np.iinfo(int).max).min(axis=0), touched.max(axis=0)
    if np.any((high >= 0) & (low != high)):
        raise ValueError("two rigid bodies share a node: label them as one body")
    return high


def build_mesh(model: VoxelModel, axis: int, fine_planes, reading: str, s: int):
    """The fine mesh of the deformable voxels the planes reach (only between them if cut), its
    nodes' fine grid indices, the body each is tied to and whether it lies on a plane."""
    from skfem import MeshHex

    h = model.dx / s
    mesh = MeshHex.init_tensor(*[np.arange(n * s + 1) * h for n in model.youngs.shape])
    cell = np.floor(mesh.p[:, mesh.t].mean(axis=1) / h).astype(int)  # fine cell of each element, (3, e)
    keep = (model.youngs[tuple(cell // s)] > 0) & (model.body[tuple(cell // s)] < 0)
    if reading == "cut":
        keep &= (cell[axis] >= fine_planes[0]) & (cell[axis] < fine_planes[1])
    for _ in range(2):  # the second pass drops the pieces the planes do not reach
        mesh = mesh.remove_elements(np.flatnonzero(~keep))
        index = np.rint(mesh.p.T / h).astype(int)
        tied, on_plane = node_bodies(index, model.body, s), np.isin(index[:, axis], fine_planes)
        n, bodies = len(index), np.flatnonzero(tied >= 0)
        edges = np.concatenate([np.stack([mesh.t[0], mesh.t[k]]) for k in range(1, 8)]
                               + [np.stack([bodies, n + tied[bodies]])], axis=1)
        graph = sparse.coo_matrix((np.ones(edges.shape[1]), tuple(edges)), shape=(n + model.body.max() + 1,) * 2)
        label = connected_components(graph, directed=False)[1]
        keep = np.isin(label[mesh.t[0]], label[:n][on_plane])
        if keep.all():
            break
    return mesh, index, tied, on_plane


def tie_map(coords, tied, constrained, dx):
    """(T, free): u = T q, q the free dofs (neither tied nor ``constrained``) and six unknowns per
    rigid body (c, and theta dx so that every unknown is a length)."""
    free = np.flatnonzero(~np.repeat(tied >= 0, 3) & ~constrained)
    rows, cols, vals = [free], [np.arange(free.size)], [np.ones(free.size)]
    ids, body = np.unique(tied[tied >= 0], return_inverse=True)
    nodes = np.flatnonzero(tied >= 0)
    centroid = np.stack([np.bincount(body, coords[nodes, a]) / np.bincount(body) for a in range(3)], axis=1)
    r, base = (coords[nodes] - centroid[body]) / dx, free.size + 6 * body
    for c, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # u_c = c_c + theta_j r_k - theta_k r_j
        rows += [3 * nodes + c] * 3
        cols += [base + c, base + 3 + j, base + 3 + k]
        vals += [np.ones(nodes.size), r[:, k], -r[:, j]]
    tie = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(3 * len(tied), free.size + 6 * ids.size))
    return tie, free


def interpolation(index, free, bodies, ratio, cells):
    """(P, coarse dofs): trilinear interpolation to the ``free`` dofs (3 node + component, the nodes'
    grid indices ``index``) from a grid ``ratio`` times coarser, of ``cells`` cells per axis, and
    the identity on the bodies' unknowns; the coarse dofs it uses, 3 coarse node + component."""
    node, component = free // 3, free % 3
    xi = index[node] / ratio
    base = np.minimum(np.floor(xi), cells - 1)
    t, grid = xi - base, cells + 1
    rows, cols, vals = [], [], []
    for corner in itertools.product((0, 1), repeat=3):
        rows.append(np.arange(free.size))
        cols.append(3 * np.ravel_multi_index(tuple((base + corner).astype(int).T), grid) + component)
        vals.append(np.prod(np.where(np.array(corner, bool), t, 1 - t), axis=1))
    nodal = 3 * np.prod(grid)
    rows, cols = rows + [free.size + np.arange(6 * bodies)], cols + [nodal + np.arange(6 * bodies)]
    p = sparse.csc_matrix((np.concatenate(vals + [np.ones(6 * bodies)]), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(free.size + 6 * bodies, nodal + 6 * bodies))
    p.eliminate_zeros()
    used = np.flatnonzero(np.diff(p.indptr))
    return p[:, used].tocsr(), used[used < nodal]


def multigrid_cg(a, b, index, free, bodies, s, shape, rtol=1e-10):
    """CG preconditioned by a symmetric V-cycle (a damped Jacobi sweep before and after each coarse
    correction) on grids coarsened by halves (and s's odd factor) down to the voxel corners, then
    by halves, with Galerkin coarse matrices and the bodies' unknowns on every level. Returns
    (q, iterations)."""
    twos = (s & -s).bit_length() - 1  # s = 2^twos odd
    ratios, cells, levels = [2] * twos + ([s >> twos] if s >> twos > 1 else []), np.array(shape) * s, []
    while a.shape[0] > COARSEST:
        inverse_diagonal = 1.0 / a.diagonal()
        v = np.random.default_rng(0).standard_normal(a.shape[0])
        for _ in range(20):  # power iterations for the largest eigenvalue of D^-1 A
            w = inverse_diagonal * (a @ v)
            largest, v = np.linalg.norm(w) / np.linalg.norm(v), w
        ratio = ratios.pop(0) if ratios else 2
        cells = -(-cells // ratio)
        p, free = interpolation(index, free, bodies, ratio, cells)
        index = np.stack(np.unravel_index(np.arange(np.prod(cells + 1)), tuple(cells + 1)), axis=1)
        # 1.2 / largest < 2 / largest: the sweep converges, so the cycle is positive definite
        levels.append((a, 1.2 / largest * inverse_diagonal, p))
        a = (p.T @ a @ p).tocsr()
    coarse = splu(a.tocsc())

    def cycle(r):  # not recursive: a closure that calls itself would keep the levels alive
        down = []
        for matrix, smoother, p in levels:  # smooth, pass the residual down
            down.append((r, smoother * r))
            r = p.T @ (r - matrix @ down[-1][1])
        x = coarse.solve(r)
        for (matrix, smoother, p), (r, x_level) in zip(levels[::-1], down[::-1]):  # correct, smooth
            x = x_level + p @ x
            x += smoother * (r - matrix @ x)
        return x

    operator = levels[0][0] if levels else a  # CG written out: scipy's rtol keyword needs scipy 1.12
    q, r = np.zeros_like(b), b.copy()
    z = cycle(r)
    direction, rz = z.copy(), r @ z
    for iteration in range(1, 501):
        image = operator @ direction
        step = rz / (direction @ image)
        q, r = q + step * direction, r - step * image
        if np.linalg.norm(r) <= rtol * np.linalg.norm(b):
            return q, iteration
        z = cycle(r)
        rz, previous = r @ z, rz
        direction = z + rz / previous * direction
    raise RuntimeError(f"CG did not reach rtol {rtol} in 500 iterations")


def solve_split(model: VoxelModel, axis: int = 0, planes=None, reading: str = "cut", s: int = 2,
                solver: str = "auto") -> dict:
    """E_app [Pa] at s elements per voxel edge, planes in voxels from the low face (default: the
    grip planes); solver auto, direct or cg. With the unknowns, CG iterations, and the two
    grips' force balance (F_high + F_low) / F_high [-]."""
    planes = model.grip_planes(axis) if planes is None else planes
    fine = np.rint(np.array(planes) * s).astype(int)
    if reading not in READINGS or np.any(np.abs(np.array(planes) * s - fine) > 1e-9):
        raise ValueError(f"reading {reading!r} (one of {READINGS}), planes {planes} voxels: nodes at s = {s}? "
                         "(an even s puts the voxel centres on nodes)")
    mesh, index, tied, on_plane = build_mesh(model, axis, fine, reading, s)
    if 3 * len(tied) > MAX_UNKNOWNS:
        raise MemoryError(f"{3 * len(tied)} unknowns at s = {s}: over MAX_UNKNOWNS = {MAX_UNKNOWNS}")
    along = index[:, axis]
    low, high = (along <= fine[0], along >= fine[1]) if reading == "kept" else (along == fine[0], along == fine[1])
    if np.any((low | high) & (tied >= 0)):
        raise ValueError("a rigid body reaches a driven node")
    across, plane = [c for c in range(3) if c != axis], np.flatnonzero(along == fine[0])
    centre = np.array(model.youngs.shape)[across] * s / 2
    pivot = plane[np.argmin(np.sum((index[plane][:, across] - centre) ** 2, axis=1))]
    line = plane[index[plane, across[1]] == index[pivot, across[1]]]
    arm = line[np.argmax(np.abs(index[line, across[0]] - index[pivot, across[0]]))]
    if arm == pivot:
        raise ValueError("the low plane has no second node in line with its pivot to hold the rotation")
    low, high = np.flatnonzero(low), np.flatnonzero(high)
    constrained = np.zeros(3 * len(tied), bool)
    constrained[np.concatenate([3 * low, 3 * high]) + axis] = True
    constrained[[3 * pivot + across[0], 3 * pivot + across[1], 3 * arm + across[1]]] = True

    stiffness = assemble(model, mesh, s)
    delta = STRAIN * (planes[1] - planes[0]) * model.dx
    prescribed = np.zeros(3 * len(tied))
    prescribed[3 * low + axis], prescribed[3 * high + axis] = -0.5 * delta, 0.5 * delta
    tie, free = tie_map(mesh.p.T, tied, constrained, model.dx)
    reaction_rows = stiffness[np.concatenate([3 * high, 3 * low]) + axis]
    rhs = -(tie.T @ (stiffness @ prescribed))
    coupled = stiffness @ tie
    del stiffness  # at most two matrices of the stiffness's size at once
    reduced = (tie.T @ coupled).tocsr()
    del coupled
    if solver == "direct" or (solver == "auto" and reduced.shape[0] <= DIRECT_LIMIT):
        q, iterations = spsolve(reduced.tocsc(), rhs), 0
    else:
        q, iterations = multigrid_cg(reduced, rhs, index, free, (tie.shape[1] - free.size) // 6, s,
                                     np.array(model.youngs.shape))
    forces = reaction_rows @ (tie @ q + prescribed)
    f_high, f_low = forces[:high.size].sum(), forces[high.size:].sum()
    area = np.prod(np.array(model.youngs.shape)[across]) * model.dx**2
    return {"split": s, "youngs_modulus": float(f_high / area / STRAIN), "unknowns": int(reduced.shape[0]),
            "iterations": iterations, "force_balance": float((f_high + f_low) / f_high)}


def richardson(splits, values) -> dict:
    """The value at h -> 0 (h ~ 1 / split) from the two finest splits assuming first and second
    order, and the observed order from the three finest (None with fewer, or not monotone)."""
    s, v = np.asarray(splits, float), np.asarray(values, float)
    ratio = s[-1] / s[-2] if len(s) > 1 else None
    out = {f"order_{p}": float(v[-1] + (v[-1] - v[-2]) / (ratio**p - 1)) if ratio else None for p in (1, 2)}
    out["observed_order"] = None
    if len(v) > 2 and (v[-2] - v[-3]) * (v[-1] - v[-2]) > 0 and np.isclose(s[-2] / s[-3], ratio):
        out["observed_order"] = float(np.log((v[-2] - v[-3]) / (v[-1] - v[-2])) / np.log(ratio))
    return out


def apparent_modulus(model: VoxelModel, axis: int = 0, planes=None, reading: str = "cut", splits=(2, 4),
                     solver: str = "auto") -> dict:
    """E_app [Pa] per split and extrapolated (``richardson``), with each solve's diagnostics."""
    solves = [solve_split(model, axis, planes, reading, s, solver) for s in splits]
    values = [r["youngs_modulus"] for r in solves]
    return {"reading": reading, "splits": list(splits), "values": values, "solves": solves,
            **richardson(splits, values)}


def read_warpsph_output(directory) -> tuple[VoxelModel, int]:
    """(the voxel model, the loading axis) of a warpsph specimen run: the first VTU frame's reference
    positions (voxel centres), material_id and body_id, and run.json's materials, spacing, extent
    and grip layers."""
    import meshio

    directory = Path(directory)
    run = json.loads((directory / "run.json").read_text())
    params, derived = run["parameters"], run["derived"]
    dx, axis = derived["spacing"], "xyz".index(params["axis"])
    extent = np.array(derived.get("extent") or [derived["edge"]] * 3)
    frame = meshio.read(directory / run["frames"][0]["file"])
    x = np.asarray(frame.point_data["reference_position"], np.float64)
    if "extent" in derived:  # an image or grains: a phase file's [materials.NAME], by default COx's
        tables = tomllib.loads(Path(params["microstructure"]["phases"] or DEFAULT_PHASES).read_text())["materials"]
        materials = [{"kind": tables[name].get("kind", "elastic"), "youngs_modulus": tables[name].get("youngs-modulus"),
                      "poisson_ratio": tables[name].get("poisson-ratio")} for name in derived["materials"]]
    else:
        materials = [params[name] for name in derived["materials"]]
    material_id = frame.point_data["material_id"]
    body_id = frame.point_data.get("body_id", np.full(len(x), -1))
    if np.any(np.array([m["kind"] == "rigid" for m in materials])[material_id] != (body_id >= 0)):
        raise ValueError("body_id and the rigid materials disagree")
    shape = tuple(np.rint(extent / dx).astype(int))
    youngs, poisson, body = np.zeros(shape), np.zeros(shape), np.full(shape, -1)
    ijk = tuple(np.rint((x + 0.5 * extent) / dx - 0.5).astype(int).T)
    constants = np.array([(np.inf, 0.0) if m["kind"] == "rigid" else (m["youngs_modulus"], m["poisson_ratio"])
                          for m in materials])  # a rigid voxel's are never read
    (youngs[ijk], poisson[ijk]), body[ijk] = constants[material_id].T, body_id
    model = VoxelModel(youngs, poisson, body, dx, int(derived["grip_layers"]))
    low, high = model.grip_planes(axis)
    if not np.isclose((high - low) * dx, derived["gauge_length"]):
        raise ValueError(f"the grip planes are {(high - low) * dx} m apart, run.json's gauge {derived['gauge_length']}")
    return model, axis
