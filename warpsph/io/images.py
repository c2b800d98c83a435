"""Labelled 3D voxel images: reading, cropping, coarsening, rigid bodies (host code, numpy only).

A label image is a 3D integer array indexed (z, y, x), C order with x fastest (docs/theory_specimens.md, 'Voxel images'):
``labels[k, j, i]`` is the voxel k planes up, j rows in and i columns across. Readers by suffix:

* ``.npy``: ``np.load`` (no pickles);
* ``.tif`` / ``.tiff``: tifffile, a multi-page stack giving (Z, Y, X) (also one written slice
  by slice with tifffile's own metadata, which reads as one series a slice); colour refused;
* ``.raw``: headerless, so the shape (NZ, NY, NX), the dtype and the byte order come from the
  user (the Digital Rocks Portal states them in the description, not in the file), and the file
  size must equal nz*ny*nx*itemsize exactly.

Every bad input raises :class:`warpsph.io.params.ParameterError` naming the parameter (``image``,
``image_shape``, ``image_dtype``, ``image_byte_order``, ``crop``, ``coarsen``, ``rigid_labels``).
"""

from __future__ import annotations

import operator
from pathlib import Path

import numpy as np

from warpsph.io.params import ParameterError

RAW_DTYPES = ("uint8", "uint16", "int16", "int32", "uint32")
BYTE_ORDERS = ("little", "big")
SUFFIXES = (".npy", ".tif", ".tiff", ".raw")
# A bincount over the label range beats a sort while the range is this small; beyond it
# (sparse int32 labels), np.unique.
_DENSE_RANGE = 1 << 20


def read_labels(path, shape=None, dtype=None, byte_order: str = "little") -> np.ndarray:
    """The 3D integer label image of ``path`` as a (z, y, x) array in native byte order.

    shape: (NZ, NY, NX) voxels and dtype: one of RAW_DTYPES by name, both for a ``.raw`` file only
    (the other formats carry their own); byte_order: little or big, for a ``.raw`` file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ParameterError("image", str(path), f"a file ending in {', '.join(SUFFIXES)}")
    if not path.is_file():
        raise ParameterError("image", str(path), "an existing file")
    if byte_order not in BYTE_ORDERS:
        raise ParameterError("image_byte_order", byte_order, f"one of {BYTE_ORDERS}")
    if suffix == ".raw":
        labels = _read_raw(path, shape, dtype, byte_order)
    else:
        if shape is not None:
            raise ParameterError("image_shape", shape, f"not given for a {suffix} image (it carries its own shape)")
        if dtype is not None:
            raise ParameterError("image_dtype", dtype, f"not given for a {suffix} image (it carries its own dtype)")
        labels = _read_npy(path) if suffix == ".npy" else _read_tiff(path)
    return checked_labels(labels, str(path))


def checked_labels(labels, where: str = "array") -> np.ndarray:
    """labels as a C-ordered (z, y, x) integer array in native byte order, or ParameterError."""
    labels = np.asarray(labels)
    if labels.ndim != 3:
        raise ParameterError("image", f"{where}: {labels.ndim} dimensions, shape {labels.shape}",
                             "a 3D image (z, y, x)")
    if labels.dtype.kind not in "iu":
        raise ParameterError("image", f"{where}: dtype {labels.dtype}", "integer labels")
    if labels.size == 0:
        raise ParameterError("image", f"{where}: shape {labels.shape}", "an image of at least one voxel")
    return np.ascontiguousarray(labels, dtype=labels.dtype.newbyteorder("="))


def _read_npy(path: Path) -> np.ndarray:
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, OSError) as error:
        raise ParameterError("image", str(path), f"a readable .npy array ({error})")


def _read_tiff(path: Path) -> np.ndarray:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            series = tif.series
            # a colour channel (S) would otherwise pass as a third spatial axis
            for s in series:
                if "S" in s.axes:
                    raise ParameterError("image", f"{path}: axes {s.axes}", "a single-channel TIFF stack")
            # slices written one by one with their own shape metadata read as one series each
            if len(series) > 1 and all(s.ndim == 2 and s.shape == series[0].shape for s in series):
                return np.stack([s.asarray() for s in series])
            return series[0].asarray()
    except ParameterError:
        raise
    except (tifffile.TiffFileError, OSError, ValueError) as error:
        raise ParameterError("image", str(path), f"a readable TIFF ({error})")


def _read_raw(path: Path, shape, dtype, byte_order: str) -> np.ndarray:
    if shape is None:
        raise ParameterError("image_shape", None, "given for a .raw image: (NZ, NY, NX) voxels")
    shape = _shape(shape, "image_shape")
    if dtype not in RAW_DTYPES:
        raise ParameterError("image_dtype", dtype, f"one of {', '.join(RAW_DTYPES)} for a .raw image")
    kind = np.dtype(dtype).newbyteorder("<" if byte_order == "little" else ">")
    expected = int(np.prod(shape)) * kind.itemsize
    size = path.stat().st_size
    if size != expected:
        raise ParameterError("image_shape", shape, f"(NZ, NY, NX) filling the {size} bytes of {path.name} with "
                             f"{dtype} (this shape makes {expected} bytes)")
    return np.fromfile(path, dtype=kind).reshape(shape)


def _shape(shape, name: str) -> tuple[int, int, int]:
    """Three integers >= 1, or ParameterError."""
    try:
        values = tuple(operator.index(n) for n in shape)
    except TypeError:
        raise ParameterError(name, shape, "three integers (NZ, NY, NX)")
    if len(values) != 3 or min(values) < 1:
        raise ParameterError(name, shape, "three integers (NZ, NY, NX), each >= 1")
    return values


def crop(labels: np.ndarray, bounds) -> np.ndarray:
    """labels[z0:z1, y0:y1, x0:x1] as a C-ordered copy; bounds = (z0, z1, y0, y1, x0, x1) in voxels,
    half-open, with 0 <= a < b <= n on each axis."""
    labels = checked_labels(labels)
    try:
        values = tuple(operator.index(b) for b in bounds)
    except TypeError:
        raise ParameterError("crop", bounds, "six integers (z0, z1, y0, y1, x0, x1)")
    if len(values) != 6:
        raise ParameterError("crop", bounds, "six integers (z0, z1, y0, y1, x0, x1)")
    for axis, n in enumerate(labels.shape):
        a, b = values[2 * axis: 2 * axis + 2]
        if not 0 <= a < b <= n:
            raise ParameterError("crop", bounds, f"half-open voxel bounds with 0 <= a < b <= n on each axis of an "
                                 f"image of shape {labels.shape}")
    z0, z1, y0, y1, x0, x1 = values
    return np.ascontiguousarray(labels[z0:z1, y0:y1, x0:x1])


def coarsen(labels: np.ndarray, k: int) -> np.ndarray:
    """The majority label of each k^3 block of voxels, ties to the smallest label.

    The image is first trimmed to whole blocks: the last (n mod k) planes, rows and columns are
    dropped, so a (nz, ny, nx) image gives (nz // k, ny // k, nx // k). k = 1 returns a copy."""
    labels = checked_labels(labels)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= min(labels.shape):
        raise ParameterError("coarsen", k, f"an integer in [1, {min(labels.shape)}] (the image is {labels.shape})")
    k = int(k)
    if k == 1:
        return labels.copy()
    nz, ny, nx = (n // k for n in labels.shape)
    blocks = (labels[:nz * k, :ny * k, :nx * k].reshape(nz, k, ny, k, nx, k)
              .transpose(0, 2, 4, 1, 3, 5).reshape(nz * ny * nx, k ** 3))
    codes, values = dense_codes(blocks)
    # counts[b, c] of code c in block b, by one bincount of (block * ncodes + code); chunks of
    # blocks keep that table small when there are many distinct labels
    ncodes = len(values)
    per_chunk = max(1, (1 << 24) // ncodes)
    out = np.empty(len(blocks), labels.dtype)
    for start in range(0, len(blocks), per_chunk):
        chunk = codes[start:start + per_chunk]
        offsets = np.arange(len(chunk), dtype=np.int64)[:, None] * ncodes
        counts = np.bincount((chunk + offsets).ravel(), minlength=len(chunk) * ncodes).reshape(len(chunk), ncodes)
        # argmax takes the first maximum, and codes ascend with the label
        out[start:start + len(chunk)] = values[np.argmax(counts, axis=1)]
    return out.reshape(nz, ny, nx)


def dense_codes(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(codes, values): codes 0..n-1 of labels' shape with values[codes] == labels, values sorted."""
    low, high = int(labels.min()), int(labels.max())
    if high - low < _DENSE_RANGE:
        # non-negative labels index the lookup table as they are, without a widened copy
        shifted = labels if 0 <= low and high < _DENSE_RANGE else labels.astype(np.int64) - low
        base = 0 if shifted is labels else low
        present = np.flatnonzero(np.bincount(shifted.ravel(), minlength=high - base + 1))
        lookup = np.zeros(high - base + 1, np.int32)
        lookup[present] = np.arange(len(present), dtype=np.int32)
        return lookup[shifted], (present + base).astype(labels.dtype)
    values, codes = np.unique(labels, return_inverse=True)
    return codes.reshape(labels.shape), values


def label_counts(labels: np.ndarray) -> dict[int, int]:
    """Voxels of each label present, by label ascending."""
    labels = checked_labels(labels)
    codes, values = dense_codes(labels)
    counts = np.bincount(codes.ravel(), minlength=len(values))
    return {int(v): int(c) for v, c in zip(values, counts)}


def solid_fraction(labels: np.ndarray, void_label: int = 0) -> float:
    """Fraction of voxels [-] whose label is not the void label."""
    labels = checked_labels(labels)
    return 1.0 - float(np.count_nonzero(labels == void_label)) / labels.size


# rows (dz, dy) after a row in C order: with their mirror images, the 8 rows around a row
_FORWARD_ROWS = ((0, 1), (1, -1), (1, 0), (1, 1))


def connected_bodies(labels: np.ndarray, rigid_labels) -> tuple[np.ndarray, int]:
    """(body id per voxel (int32, -1 outside the rigid labels), number of bodies).

    A body is a 26-connected set of voxels of one rigid label: touching grains of one label merge,
    grains of two labels are two bodies. Bodies are numbered in the C order of their first voxel.
    The voxels are first cut into runs along x (one label, consecutive voxels); two runs of one
    label in any of the 8 rows around each other touch when their x ranges, widened by one voxel,
    overlap; a union-find over those pairs (vectorised: hook each root to the smaller root of a
    pair, then pointer jumping) joins them. Cost: a few passes over the image plus the runs."""
    labels = checked_labels(labels)
    try:
        rigid = sorted({operator.index(v) for v in rigid_labels})
    except TypeError:
        raise ParameterError("rigid_labels", rigid_labels, "integer labels")
    nz, ny, nx = labels.shape
    mask = np.isin(labels, rigid)
    continues = np.zeros(labels.shape, bool)  # the voxel at x - 1 is of the same rigid run
    continues[:, :, 1:] = mask[:, :, 1:] & (labels[:, :, 1:] == labels[:, :, :-1])
    ends_later = np.zeros(labels.shape, bool)
    ends_later[:, :, :-1] = continues[:, :, 1:]
    first = mask & ~continues
    starts = np.flatnonzero(first)
    bodies = np.full(labels.size, -1, np.int32)
    if len(starts) == 0:
        return bodies.reshape(labels.shape), 0
    ends = np.flatnonzero(mask & ~ends_later)
    row, x0, x1 = starts // nx, starts % nx, ends % nx
    run_label = labels.reshape(-1)[starts]
    width = nx + 2  # row * width + x orders the runs as C order does, with room for x - 1 and x + 1
    key_start, key_end = row * width + x0, row * width + x1
    z, y = np.divmod(row, ny)
    pairs_u, pairs_v = [], []
    for dz, dy in _FORWARD_ROWS:
        r = np.flatnonzero((z + dz < nz) & (y + dy >= 0) & (y + dy < ny))
        target = ((z[r] + dz) * ny + y[r] + dy) * width
        # the runs of the target row with x_start <= x1 + 1 and x_end >= x0 - 1 (sorted, disjoint)
        lo = np.searchsorted(key_end, target + x0[r] - 1, side="left")
        hi = np.searchsorted(key_start, target + x1[r] + 1, side="right")
        count = np.maximum(hi - lo, 0)
        u = np.repeat(r, count)
        v = np.arange(count.sum()) + np.repeat(lo - (np.cumsum(count) - count), count)
        same = run_label[u] == run_label[v]
        pairs_u.append(u[same])
        pairs_v.append(v[same])
    root = _union(len(starts), np.concatenate(pairs_u), np.concatenate(pairs_v))
    is_root = root == np.arange(len(starts))
    run_body = (np.cumsum(is_root) - 1)[root].astype(np.int32)
    # every rigid voxel belongs to the last run that started at or before it
    run_of_voxel = np.cumsum(first.reshape(-1), dtype=np.int32) - 1
    flat_mask = mask.reshape(-1)
    bodies[flat_mask] = run_body[run_of_voxel[flat_mask]]
    return bodies.reshape(labels.shape), int(np.count_nonzero(is_root))


def _union(n: int, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Root of each of n nodes joined by the pairs (u, v): the smallest node of its component."""
    root = np.arange(n)
    while len(u):
        ru, rv = root[u], root[v]
        apart = ru != rv
        u, v, ru, rv = u[apart], v[apart], ru[apart], rv[apart]
        if not len(u):
            break
        # of several pairs hooking one root, one write wins; the others are joined next round
        root[np.maximum(ru, rv)] = np.minimum(ru, rv)
        while True:
            jumped = root[root]
            if np.array_equal(jumped, root):
                break
            root = jumped
    return root
