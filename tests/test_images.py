"""warpsph.io.images: one label image read back alike from .npy, TIFF and .raw; the refusals; crop and
coarsen against plain loops."""

import itertools

import numpy as np
import pytest
import tifffile

from warpsph.io.images import coarsen, crop, label_counts, read_labels, solid_fraction
from warpsph.io.params import ParameterError

# non-cubic, so that a swapped axis changes the shape; values above 255 need the 16 bits
SHAPE = (4, 5, 7)


@pytest.fixture
def image():
    return np.random.default_rng(7).integers(0, 1000, SHAPE).astype(np.uint16)


def test_formats_read_back_identical(tmp_path, image):
    np.save(tmp_path / "a.npy", image)
    tifffile.imwrite(tmp_path / "whole.tif", image, photometric="minisblack")
    with tifffile.TiffWriter(tmp_path / "pages.tiff") as tif:  # a stack written slice by slice
        for page in image:
            tif.write(page, photometric="minisblack")
    image.astype("<u2").tofile(tmp_path / "little.raw")
    image.astype(">u2").tofile(tmp_path / "big.raw")
    read = {
        "npy": read_labels(tmp_path / "a.npy"),
        "tif": read_labels(tmp_path / "whole.tif"),
        "tiff pages": read_labels(tmp_path / "pages.tiff"),
        "raw little": read_labels(tmp_path / "little.raw", shape=SHAPE, dtype="uint16"),
        "raw big": read_labels(tmp_path / "big.raw", shape=SHAPE, dtype="uint16", byte_order="big"),
    }
    for name, labels in read.items():
        assert labels.shape == SHAPE, name
        np.testing.assert_array_equal(labels, image, err_msg=name)
        assert labels.dtype.isnative, name


def test_raw_x_is_fastest(tmp_path):
    # the file's second value is voxel (z, y, x) = (0, 0, 1)
    np.arange(24, dtype=np.uint8).tofile(tmp_path / "a.raw")
    labels = read_labels(tmp_path / "a.raw", shape=(2, 3, 4), dtype="uint8")
    assert labels[0, 0, 1] == 1 and labels[0, 1, 0] == 4 and labels[1, 0, 0] == 12


def refused(name, call, *fragments):
    with pytest.raises(ParameterError) as error:
        call()
    assert error.value.name == name
    message = str(error.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_refusals(tmp_path, image):
    np.save(tmp_path / "flat.npy", image[0])
    refused("image", lambda: read_labels(tmp_path / "flat.npy"), "a 3D image", "2 dimensions")
    np.save(tmp_path / "4d.npy", image[None])
    refused("image", lambda: read_labels(tmp_path / "4d.npy"), "4 dimensions")
    np.save(tmp_path / "float.npy", image.astype(np.float32))
    refused("image", lambda: read_labels(tmp_path / "float.npy"), "integer labels", "float32")
    np.save(tmp_path / "bool.npy", image > 500)
    refused("image", lambda: read_labels(tmp_path / "bool.npy"), "integer labels", "bool")
    refused("image", lambda: read_labels(tmp_path / "a.png"), ".npy", "a.png")
    refused("image", lambda: read_labels(tmp_path / "missing.npy"), "an existing file")
    tifffile.imwrite(tmp_path / "rgb.tif", np.zeros((5, 6, 3), np.uint8), photometric="rgb")
    refused("image", lambda: read_labels(tmp_path / "rgb.tif"), "single-channel")

    image.tofile(tmp_path / "a.raw")
    refused("image_shape", lambda: read_labels(tmp_path / "a.raw", dtype="uint16"), ".raw")
    # both sizes in the message: the file's and the one the shape and dtype make
    refused("image_shape", lambda: read_labels(tmp_path / "a.raw", shape=(4, 5, 8), dtype="uint16"),
            f"{image.nbytes} bytes", f"{4 * 5 * 8 * 2} bytes")
    refused("image_shape", lambda: read_labels(tmp_path / "a.raw", shape=(4, 5, 7), dtype="uint8"),
            f"{image.nbytes} bytes", f"{4 * 5 * 7} bytes")
    refused("image_shape", lambda: read_labels(tmp_path / "a.raw", shape=(4, 35), dtype="uint16"))
    refused("image_shape", lambda: read_labels(tmp_path / "a.raw", shape=(4, 0, 7), dtype="uint16"))
    refused("image_dtype", lambda: read_labels(tmp_path / "a.raw", shape=SHAPE, dtype="float32"), "uint16")
    refused("image_dtype", lambda: read_labels(tmp_path / "a.raw", shape=SHAPE), "uint8")
    refused("image_byte_order", lambda: read_labels(tmp_path / "a.raw", shape=SHAPE, dtype="uint16",
                                                    byte_order="middle"))
    np.save(tmp_path / "a.npy", image)
    refused("image_shape", lambda: read_labels(tmp_path / "a.npy", shape=SHAPE), "carries its own shape")
    tifffile.imwrite(tmp_path / "a.tif", image, photometric="minisblack")
    refused("image_dtype", lambda: read_labels(tmp_path / "a.tif", dtype="uint16"), "carries its own dtype")


def test_crop(image):
    np.testing.assert_array_equal(crop(image, (1, 3, 0, 5, 2, 6)), image[1:3, 0:5, 2:6])
    assert crop(image, (0, 4, 0, 5, 0, 7)).flags.c_contiguous
    for bounds in [(0, 5, 0, 5, 0, 7), (2, 2, 0, 5, 0, 7), (0, 4, -1, 5, 0, 7), (0, 4, 0, 5, 0), (0, 4, 0, 5, 0, 7.0)]:
        refused("crop", lambda: crop(image, bounds))


def majority_by_loop(labels, k):
    nz, ny, nx = (n // k for n in labels.shape)
    out = np.empty((nz, ny, nx), labels.dtype)
    for z, y, x in itertools.product(range(nz), range(ny), range(nx)):
        block = labels[z * k:(z + 1) * k, y * k:(y + 1) * k, x * k:(x + 1) * k].ravel().tolist()
        best = max(block.count(v) for v in block)
        out[z, y, x] = min(v for v in block if block.count(v) == best)  # ties to the smallest label
    return out


# small sets of labels so that ties are common; negative and sparse labels take the other code paths
@pytest.mark.parametrize("values", [(0, 1, 2), (-2, 0, 5), (0, 7, 3_000_000)])
@pytest.mark.parametrize("k", [2, 3])
def test_coarsen_majority(values, k):
    rng = np.random.default_rng(k)
    labels = np.asarray(values, np.int32)[rng.integers(0, len(values), (7, 8, 10))]
    coarse = coarsen(labels, k)
    assert coarse.shape == (7 // k, 8 // k, 10 // k)  # trimmed to whole blocks
    np.testing.assert_array_equal(coarse, majority_by_loop(labels, k))


def test_coarsen_refusals(image):
    np.testing.assert_array_equal(coarsen(image, 1), image)
    for k in (0, 5, 2.0, True):
        refused("coarsen", lambda: coarsen(image, k))


def test_counts_and_solid_fraction():
    labels = np.zeros((2, 2, 3), np.uint8)
    labels[0, 0, :] = 3
    labels[1, 1, 2] = 1
    assert label_counts(labels) == {0: 8, 1: 1, 3: 3}
    assert solid_fraction(labels) == pytest.approx(4 / 12)
