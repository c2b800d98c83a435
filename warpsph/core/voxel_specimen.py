"""A labelled voxel image as a specimen's particles: one particle per solid voxel, at the voxel's
centre, with its material, its rigid body and the groups the loading needs.

The image is (z, y, x) indexed (warpsph.io.images). Void voxels hold no particle: a pore is a free
surface. Each connected piece (26-connectivity) of one rigid label is one body
(warpsph.io.microstructure.connected_bodies); touching grains of one label therefore merge, which
an image may hold and the grain generator avoids.

The grips are layers of the matrix material added outside the image at the two faces normal to
the loading axis, as many as the kernel support spans (``grip_layers``), so that no voxel of the
image is held and a grain or pore may reach the image's faces. The specimen is cut and held at the
innermost added layer; the layers beyond it mirror the image (kernels.mirror_grips), void where
their mirror image is a pore. The matrix is the material of the commonest deformable label. Damage is kept out of the grips and within support + dx of them, as
for the bar.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from warpsph.io.images import BYTE_ORDERS, RAW_DTYPES, coarsen, crop, read_labels
from warpsph.io.microstructure import (RSA_JAMMING, connected_bodies, default_radius_range, grain_fractions,
                                       random_grains, volume_fractions, voxelise)
from warpsph.core.boundary import grip_groups
from warpsph.core.model import cell_order
from warpsph.io.params import ParameterError, finite_positive, param
from warpsph.io.phases import COX_PHASES, PhaseTable, load_phases


@dataclass
class VoxelGeometry:
    """Particles of a voxel specimen, centred on the origin, in hash-grid cell order."""

    positions: np.ndarray
    """Reference positions X [m], (n, 3)."""
    material_id: np.ndarray
    """Row of ``materials`` of each particle, (n,)."""
    body_id: np.ndarray
    """Rigid body of each particle, -1 for a deformable one, (n,)."""
    materials: dict
    """name -> warpsph.io.params.Material, in material_id order."""
    groups: dict
    """grip_low, grip_high (the added layers), their planes and ghosts (warpsph.core.boundary.grip_groups),
    grip_zone (no damage), solid (the image's particles)."""
    extent: tuple[float, float, float]
    """Edge lengths of the padded box along x, y, z [m]."""
    image_shape: tuple[int, int, int]
    """(NZ, NY, NX) of the image the particles come from."""
    bodies: int
    """Number of rigid bodies."""
    matrix: str
    """Name of the matrix material (the grips' material)."""
    pores: int
    """Void voxels of the image."""
    plan: object = None
    """The scenario's load plan (scenarios.specimen.LoadPlan), set when it builds."""
    area: float = 0.0
    """Cross-section normal to the loading axis [m^2], set likewise."""
    grains: dict | None = None
    """--generate grains: the radii, the gap and the fractions reached (MicrostructureParameters.grain_record)."""
    labels: dict | None = None
    """image label -> material name, the phase table's."""

    @property
    def equivalent_radius(self) -> float:
        """No single feature: 0 (the sphere specimens' recorders take this as 'no sphere')."""
        return 0.0


def matrix_label(labels: np.ndarray, phases: PhaseTable, void_label: int) -> int:
    """The commonest label of a deformable material: the grips are made of it."""
    values, counts = np.unique(labels, return_counts=True)
    deformable = [(count, -int(value)) for value, count in zip(values, counts)
                  if value != void_label and not phases.material_of(int(value)).rigid]
    if not deformable:
        raise ParameterError("image", "rigid labels only", "an image with a deformable phase (the matrix) among its "
                             "solid voxels")
    return -max(deformable)[1]


def mirror_pores(padded: np.ndarray, image_axis: int, grip_layers: int, void_label: int) -> None:
    """Make the added layers beyond each grip plane void where their mirror image in the plane is a
    pore (in place): the grips' ghosts mirror the specimen (kernels.mirror_grips), and a pore's
    mirror is a pore. The rest of those layers stay matrix; a ghost whose image is a grain's voxel
    mirrors that rigid particle's motion and stress."""
    along = np.moveaxis(padded, image_axis, 0)  # a view: writes reach ``padded``
    plane_low, plane_high = grip_layers - 1, along.shape[0] - grip_layers
    for k in range(1, grip_layers):
        along[plane_low - k][along[plane_low + k] == void_label] = void_label
        along[plane_high + k][along[plane_high - k] == void_label] = void_label


def voxel_geometry(labels: np.ndarray, phases: PhaseTable, void_label: int, voxel_size: float, axis: int,
                   grip_layers: int, support: float) -> VoxelGeometry:
    """The particles of ``labels`` (z, y, x) with voxels of ``voxel_size`` [m], loaded along ``axis``
    (0, 1, 2 for x, y, z) through ``grip_layers`` added matrix layers at each end; ``support`` [m]
    sets the damage-free zone beside the grips."""
    labels = np.asarray(labels)
    phases.check(np.unique(labels), void_label)
    if not (labels != void_label).any():
        raise ParameterError("image", "no solid voxel", f"an image with voxels other than the void label {void_label}")
    matrix = matrix_label(labels, phases, void_label)
    body, count = connected_bodies(labels, phases.rigid_labels)
    image_axis = 2 - axis  # x is the image's last index
    pad = [(0, 0)] * 3
    pad[image_axis] = (grip_layers, grip_layers)
    padded = np.pad(labels, pad, constant_values=matrix)
    body = np.pad(body, pad, constant_values=-1)
    mirror_pores(padded, image_axis, grip_layers, void_label)
    ids = phases.material_ids(padded, void_label)
    nz, ny, nx = padded.shape
    solid = padded != void_label
    k, j, i = np.nonzero(solid)
    extent = (nx * voxel_size, ny * voxel_size, nz * voxel_size)
    x = np.stack([(i + 0.5) * voxel_size - 0.5 * extent[0], (j + 0.5) * voxel_size - 0.5 * extent[1],
                  (k + 0.5) * voxel_size - 0.5 * extent[2]], axis=1)
    index_along = np.stack([i, j, k], axis=1)[:, axis]
    layers_along = (nx, ny, nz)[axis]
    order = cell_order(x, support)
    x, index_along = x[order], index_along[order]
    material_id, body_id = ids[solid][order], body[solid][order]
    depth = np.minimum(index_along + 0.5, layers_along - index_along - 0.5) * voxel_size  # from the nearer loaded face
    inner_grip = (grip_layers - 0.5) * voxel_size
    free_of_damage = depth - inner_grip <= (support + voxel_size) * (1.0 + 1e-6)
    in_image = (index_along >= grip_layers) & (index_along < layers_along - grip_layers)
    groups = {**grip_groups(index_along, layers_along, grip_layers),
              "grip_zone": np.flatnonzero(free_of_damage), "solid": np.flatnonzero(in_image)}
    return VoxelGeometry(positions=x, material_id=material_id.astype(np.int32), body_id=body_id.astype(np.int32),
                         materials=dict(phases.materials), groups=groups, extent=extent,
                         image_shape=tuple(labels.shape), bodies=count, matrix=phases.labels[matrix],
                         labels=dict(phases.labels),
                         pores=int((labels == void_label).sum()))



GAP_VOXELS = math.sqrt(3.0)
"""Default least gap between grains, in voxels: two grains one voxel apart can still own voxels
that touch at a corner, which 26-connectivity would merge into one body."""
PHASE_FLAGS = {2: "quartz_fraction", 3: "calcite_fraction", 0: "pore_fraction"}
"""The generated labels and the fields of their volume fractions."""


def image_shape(path, shape=None) -> tuple[int, ...]:
    """(NZ, NY, NX) of an image file from its header alone: a .npy's header, a TIFF's first series,
    a .raw's given shape (its size is checked when it is read)."""
    from pathlib import Path

    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return tuple(np.load(path, mmap_mode="r", allow_pickle=False).shape)  # a map: nothing read
        if suffix in (".tif", ".tiff"):
            import tifffile

            with tifffile.TiffFile(path) as tif:
                return tuple(tif.series[0].shape)
    except Exception:  # an unreadable header: read_labels names the problem
        return (0, 0, 0)
    return tuple(shape) if shape is not None else (0, 0, 0)


@dataclass(frozen=True)
class MicrostructureParameters:
    """Where a voxel specimen's labels come from: a segmented image or the grain generator."""

    image: str | None = param(None, "labelled 3D voxel image, indexed (z, y, x): .npy, .tif/.tiff stack, or .raw with "
                              "--image-shape and --image-dtype; one particle per solid voxel", metavar="FILE")
    image_shape: tuple[int, int, int] | None = param(None, ".raw image: voxels along z, y and x", metavar="NZ NY NX")
    image_dtype: str | None = param(None, ".raw image: the voxel type", choices=RAW_DTYPES)
    image_byte_order: str = param("little", ".raw image: byte order", choices=BYTE_ORDERS)
    voxel_size: float | None = param(None, "voxel edge of --image or --generate grains [m] (default: --spacing)",
                                     metavar="METRES")
    crop: tuple[int, int, int, int, int, int] | None = param(
        None, "keep the image's voxels z0 <= k < z1, y0 <= j < y1, x0 <= i < x1", metavar="Z0 Z1 Y0 Y1 X0 X1")
    coarsen: int = param(1, "replace each K^3 block of the (cropped) image by its majority label [-]", metavar="K")
    void_label: int = param(0, "label of empty voxels: pores, free surfaces inside the specimen", metavar="LABEL")
    phases: str | None = param(None, "TOML file mapping labels to materials ([phases], [materials.NAME]; "
                               "docs/examples/cox_phases.toml); default: the synthetic COx-like claystone of "
                               "warpsph.io.phases (1 clay, 2 quartz, 3 calcite, both rigid; 0 void)", metavar="FILE")
    support_voxels: float = param(2.5, "--image / --generate grains: kernel support radius in voxels [-] (sets h; "
                                  "--h is for the built-in shapes)", metavar="K")
    seed: int = param(0, "--generate grains: random seed, an integer >= 0 (the same seed, edge, radii and gap give "
                      "the same grains)")
    quartz_fraction: float = param(0.15, "--generate grains: volume fraction of quartz grains (label 2) [-] (the "
                                   "three fractions at most 0.38 together)", metavar="PHI")
    calcite_fraction: float = param(0.15, "--generate grains: volume fraction of calcite grains (label 3) [-]",
                                    metavar="PHI")
    pore_fraction: float = param(0.03, "--generate grains: volume fraction of spherical pores (label 0) [-]",
                                 metavar="PHI")
    grain_radius_min: float | None = param(None, "--generate grains: smallest grain radius [m] (default: a fifth of "
                                           "the largest, 5e-6 beside its default 2.5e-5, or 2.5 voxels if more, so "
                                           "that a grain spans the default kernel support; at most the largest)",
                                           metavar="METRES")
    grain_radius_max: float | None = param(None, "--generate grains: largest grain radius [m], at most half the edge "
                                           "(default: 2.5e-5, or 6.25 voxels if more, but at most 25/64 of the edge; "
                                           "with only --grain-radius-min given, at least that)", metavar="METRES")
    grain_gap: float | None = param(None, "--generate grains: least surface-to-surface distance between grains [m] "
                                    "(default: sqrt(3) voxels, which keeps two grains' voxels from touching at a "
                                    "corner; a resolution study gives its coarsest voxel's, to keep one "
                                    "microstructure at every resolution)", metavar="METRES")

    MAX_COARSEN = 64

    def validate(self, generated: bool) -> None:
        """Ranges of what is given; ``generated``: --generate grains (else an image)."""
        if self.voxel_size is not None:
            finite_positive("voxel_size", self.voxel_size)
        if generated and self.image is not None:
            raise ParameterError("image", self.image, "left out with --generate grains (the labels come from one)")
        if not generated:
            for name in ("image_shape", "image_dtype", "crop"):
                if self.image is None and getattr(self, name) is not None:
                    raise ParameterError(name, getattr(self, name), "given only with --image")
        if not isinstance(self.coarsen, int) or not 1 <= self.coarsen <= self.MAX_COARSEN:
            raise ParameterError("coarsen", self.coarsen, f"an integer in [1, {self.MAX_COARSEN}]")
        if not (math.isfinite(self.support_voxels) and 1.2 <= self.support_voxels <= 8.0):
            raise ParameterError("support_voxels", self.support_voxels, "in [1.2, 8] voxels (below 1.2 the corrected "
                                 "gradient has too few neighbours)")
        if generated:
            total = 0.0
            for name in PHASE_FLAGS.values():
                value = getattr(self, name)
                if not (math.isfinite(value) and 0.0 <= value < 1.0):
                    raise ParameterError(name, value, "in [0, 1)")
                if total + value > RSA_JAMMING:
                    raise ParameterError(name, value, f"at most {RSA_JAMMING - total:.4g}, so that the quartz, calcite "
                                         f"and pore fractions make at most {RSA_JAMMING} together (random sequential "
                                         f"addition of spheres jams near it)")
                total += value
            if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
                raise ParameterError("seed", self.seed, "an integer >= 0")
            if self.grain_radius_min is not None:
                finite_positive("grain_radius_min", self.grain_radius_min)
            if self.grain_radius_max is not None:
                finite_positive("grain_radius_max", self.grain_radius_max)
                if self.grain_radius_min is not None and self.grain_radius_max < self.grain_radius_min:
                    raise ParameterError("grain_radius_max", self.grain_radius_max,
                                         f">= grain_radius_min = {self.grain_radius_min:.4g} m")
            if self.grain_gap is not None:
                finite_positive("grain_gap", self.grain_gap)

    def grain_radii(self, voxel_size: float, edge_voxels: int) -> tuple[float, float]:
        """(smallest, largest) grain radius [m] of --generate grains in a cube of edge_voxels voxels
        of voxel_size [m]: those given, the other (or both) from the box's defaults
        (warpsph.io.microstructure.default_radius_range) kept on its side of the given one."""
        r_min, r_max = default_radius_range(edge_voxels * voxel_size, voxel_size)
        if self.grain_radius_min is not None and self.grain_radius_max is not None:
            return self.grain_radius_min, self.grain_radius_max
        if self.grain_radius_min is not None:
            return self.grain_radius_min, max(r_max, self.grain_radius_min)
        if self.grain_radius_max is not None:
            return min(r_min, self.grain_radius_max), self.grain_radius_max
        return r_min, r_max

    def grain_gap_in(self, voxel_size: float) -> float:
        """Least surface-to-surface distance between grains [m]: --grain-gap, or sqrt(3) voxels."""
        return self.grain_gap if self.grain_gap is not None else GAP_VOXELS * voxel_size

    def validate_grains(self, voxel_size: float, edge_voxels: int) -> None:
        """--generate grains' radii against the box: the largest at most half its edge."""
        r_min, r_max = self.grain_radii(voxel_size, edge_voxels)
        edge = edge_voxels * voxel_size
        if r_max > 0.5 * edge:
            name = "grain_radius_max" if self.grain_radius_max is not None else "grain_radius_min"
            raise ParameterError(name, getattr(self, name), f"at most half the box edge, {0.5 * edge:.4g} m "
                                 f"({edge_voxels} voxels of {voxel_size:.4g} m)")

    def voxel_count(self, edge_voxels: int) -> int:
        """Voxels the labels will have, from the file's header (nothing read) or the generator's
        cube: an upper bound on the particles, for a check before anything is read or allocated."""
        if self.image is None:
            return edge_voxels**3
        shape = image_shape(self.image, self.image_shape)
        if self.crop is not None:
            z0, z1, y0, y1, x0, x1 = self.crop
            shape = (z1 - z0, y1 - y0, x1 - x0)
        return int(np.prod([n // self.coarsen for n in shape]))

    def phase_table(self) -> PhaseTable:
        return COX_PHASES if self.phases is None else load_phases(self.phases)

    def generate(self, voxel_size: float, edge_voxels: int):
        """(grains, labels): --generate grains in a cube of edge_voxels voxels of voxel_size [m] and
        its (z, y, x) label image (clay 1 around them). A packing the generator cannot reach is a
        ParameterError named by the field of the phase it left short (quartz_fraction, ...)."""
        edge = edge_voxels * voxel_size
        fractions = {label: getattr(self, name) for label, name in PHASE_FLAGS.items()}
        fractions = {label: value for label, value in fractions.items() if value > 0}
        try:
            grains = random_grains(edge, fractions, self.grain_radii(voxel_size, edge_voxels),
                                   gap=self.grain_gap_in(voxel_size), seed=self.seed) if fractions else []
        except ParameterError as error:
            raise self._named(error) from None
        return grains, voxelise(grains, (edge_voxels,) * 3, voxel_size, background=1)

    @staticmethod
    def _named(error: ParameterError) -> ParameterError:
        """The generator's error named by the field it comes from."""
        if error.name.startswith("fractions["):
            label = int(error.name[len("fractions["):-1])
            return ParameterError(PHASE_FLAGS.get(label, "quartz_fraction"), error.value, error.allowed + "; lower "
                                  "the fractions, widen --grain-radius-min to --grain-radius-max or narrow --grain-gap")
        names = {"radius_range": "grain_radius_max", "gap": "grain_gap", "fractions": "quartz_fraction"}
        return ParameterError(names.get(error.name, error.name), error.value, error.allowed)

    def grain_record(self, grains, labels: np.ndarray, voxel_size: float, edge_voxels: int) -> dict:
        """run.json's account of --generate grains: the radii and gap used (given or the box's
        defaults), the grains of each phase, their target fractions, the fractions the spheres
        reach inside the box and those of the voxels."""
        r_min, r_max = self.grain_radii(voxel_size, edge_voxels)
        gap = self.grain_gap_in(voxel_size)
        names = {label: name[:-len("_fraction")] for label, name in PHASE_FLAGS.items()}
        spheres = grain_fractions(grains, edge_voxels * voxel_size)
        voxels = volume_fractions(labels)
        return {"seed": self.seed, "radius_min": r_min, "radius_max": r_max,
                "radius_min_voxels": r_min / voxel_size, "radius_max_voxels": r_max / voxel_size,
                "radii": "given" if self.grain_radius_min is not None and self.grain_radius_max is not None else
                "default" if self.grain_radius_min is None and self.grain_radius_max is None else "partly given",
                "gap": gap, "gap_voxels": gap / voxel_size,
                "count": {names[k]: sum(g.label == k for g in grains) for k in PHASE_FLAGS},
                "target_fractions": {names[k]: getattr(self, name) for k, name in PHASE_FLAGS.items()},
                "fractions": {names[k]: spheres.get(k, 0.0) for k in PHASE_FLAGS},
                "voxel_fractions": {names[k]: voxels.get(k, 0.0) for k in PHASE_FLAGS}}

    def labels(self, voxel_size: float, edge_voxels: int) -> np.ndarray:
        """The (z, y, x) label image: the file read, cropped and coarsened, or grains generated in a
        cube of edge_voxels voxels of voxel_size [m]."""
        if self.image is None:
            return self.generate(voxel_size, edge_voxels)[1]
        labels = read_labels(self.image, self.image_shape, self.image_dtype, self.image_byte_order)
        if self.crop is not None:
            labels = crop(labels, self.crop)
        if self.coarsen > 1:
            labels = coarsen(labels, self.coarsen)
        return labels
