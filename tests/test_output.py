"""Unit tests of warpsph.io.output: VTU frames, the PVD series, CSV/JSON, and all-or-nothing writes."""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
import pyvista as pv

from warpsph.io import output
from warpsph.io.output import PvdSeries, write_csv, write_json, write_vtu

# The .pvd and the CSVs store values with "%.9g": a relative rounding error of at most half a unit
# in the 9th significant digit, 5e-9. Allow a little over that for the binary <-> decimal step.
NINE_DIGITS_RTOL = 6e-9

VTK_VERTEX = 1


def _frame(n: int, seed: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Points and point data of the kinds the runner writes: float32 scalars/vectors/tensors, int32."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.1, 0.1, size=(n, 3))
    data = {
        "damage": rng.uniform(0.0, 1.0, size=n).astype(np.float32),
        "neighbour_count": rng.integers(0, 50, size=n).astype(np.int32),
        "velocity": rng.normal(size=(n, 3)).astype(np.float32),
        # row-major 3x3 tensor flattened to 9 components, as runner.frame_data does
        "stress": rng.normal(scale=1e8, size=(n, 3, 3)).astype(np.float32).reshape(n, 9),
    }
    return points, data


def _listing(directory) -> list[str]:
    """Every entry of a directory, hidden temporary files included."""
    return sorted(os.listdir(directory))


# ---- write_vtu ----------------------------------------------------------------------------------

def test_write_vtu_is_read_by_pyvista_with_vertex_cells_and_point_data(tmp_path):
    n = 7
    points, data = _frame(n, seed=1)
    path = tmp_path / "frame.vtu"
    write_vtu(path, points, data)

    assert _listing(tmp_path) == ["frame.vtu"]  # no temporary file left beside it
    mesh = pv.read(path)
    assert isinstance(mesh, pv.UnstructuredGrid)
    assert mesh.n_points == n
    # binary float64 points: stored exactly
    np.testing.assert_array_equal(mesh.points, points)
    # one vertex cell per particle, cell i holding point i
    assert mesh.n_cells == n
    assert set(np.asarray(mesh.celltypes).tolist()) == {VTK_VERTEX}
    np.testing.assert_array_equal(mesh.cell_connectivity, np.arange(n))

    assert set(mesh.point_data.keys()) == set(data)
    expected_shapes = {"damage": (n,), "neighbour_count": (n,), "velocity": (n, 3), "stress": (n, 9)}
    for name, shape in expected_shapes.items():
        assert mesh.point_data[name].shape == shape, name
        # binary arrays: the values come back bit for bit, in the same component order
        np.testing.assert_array_equal(mesh.point_data[name], data[name], err_msg=name)
    assert np.issubdtype(mesh.point_data["neighbour_count"].dtype, np.integer)


def test_write_vtu_replaces_an_existing_frame(tmp_path):
    path = tmp_path / "frame.vtu"
    write_vtu(path, *_frame(5, seed=2))
    points, data = _frame(9, seed=3)
    write_vtu(path, points, data)
    mesh = pv.read(path)
    assert mesh.n_points == 9
    np.testing.assert_array_equal(mesh.point_data["damage"], data["damage"])
    assert _listing(tmp_path) == ["frame.vtu"]


# ---- PvdSeries ----------------------------------------------------------------------------------

def _pvd_entries(path) -> list[tuple[str, str]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(d.get("timestep"), d.get("file")) for d in root.iter("DataSet")]


def test_pvd_series_lists_frames_with_their_times_in_order(tmp_path):
    # times with more than 9 significant digits, and one exactly representable in 9, so a
    # coarser format (e.g. %g's 6 digits) would fail the tolerance below
    times = [0.0, 1.23456789e-6, 7.304436803025161e-06, 2.2194250286114918e-05]
    frames = [_frame(4 + k, seed=10 + k) for k in range(len(times))]
    series = PvdSeries(tmp_path, "bar")
    for k, (t, (points, data)) in enumerate(zip(times, frames)):
        written = series.add(t, points, data)
        assert written == tmp_path / f"bar_{k:04d}.vtu"
        # the collection is valid after every frame, listing exactly the frames so far
        assert [f for _, f in _pvd_entries(series.path)] == [f"bar_{i:04d}.vtu" for i in range(k + 1)]
        assert len(pv.get_reader(series.path).time_values) == k + 1

    assert series.path == tmp_path / "bar.pvd"
    assert _listing(tmp_path) == ["bar.pvd"] + [f"bar_{k:04d}.vtu" for k in range(len(times))]
    assert series.frames == [(t, f"bar_{k:04d}.vtu") for k, t in enumerate(times)]

    stored = [float(t) for t, _ in _pvd_entries(series.path)]
    np.testing.assert_allclose(stored, times, rtol=NINE_DIGITS_RTOL, atol=0.0)  # %.9g in the pvd
    assert stored[1] == 1.23456789e-6  # 9 significant digits are kept exactly

    reader = pv.get_reader(series.path)
    assert isinstance(reader, pv.PVDReader)
    np.testing.assert_allclose(reader.time_values, times, rtol=NINE_DIGITS_RTOL, atol=0.0)  # %.9g in the pvd
    assert list(reader.time_values) == sorted(reader.time_values)

    # each time value maps to its own frame's data
    for t, (points, data) in zip(reader.time_values, frames):
        reader.set_active_time_value(t)
        block = reader.read()[0]
        assert block.n_points == points.shape[0]
        np.testing.assert_array_equal(block.point_data["stress"], data["stress"])


def test_pvd_series_quotes_file_names(tmp_path):
    stem = 'a&b "c"'
    series = PvdSeries(tmp_path, stem)
    points, data = _frame(3, seed=20)
    series.add(0.5, points, data)
    assert [f for _, f in _pvd_entries(series.path)] == [f"{stem}_0000.vtu"]
    reader = pv.get_reader(series.path)
    np.testing.assert_allclose(reader.time_values, [0.5], rtol=NINE_DIGITS_RTOL)  # %.9g in the pvd
    assert reader.read()[0].n_points == 3


# ---- write_csv / write_json ---------------------------------------------------------------------

def test_write_csv_header_is_exact_and_values_round_trip(tmp_path):
    header = ["x", "damage", "u_x", "v_x", "strain_xx", "stress_xx"]
    rng = np.random.default_rng(5)
    rows = 13
    columns = [rng.normal(scale=s, size=rows) for s in (1e-1, 1.0, 1e-3, 1e2, 1e-2, 1e8)]
    columns[1][0] = 0.0
    columns[2][1] = np.pi * 1e-300   # tiny magnitudes keep their digits too
    columns[3] = columns[3].astype(np.float32)  # float32 input, as the runner's fields are
    path = tmp_path / "profile.csv"
    write_csv(path, header, columns)

    raw = path.read_bytes()
    assert b"\r" not in raw  # '\n' line ends, not the csv module's default '\r\n'
    text = raw.decode("utf-8")
    assert text.endswith("\n")
    lines = text.split("\n")[:-1]
    assert lines[0] == "x,damage,u_x,v_x,strain_xx,stress_xx"
    assert len(lines) == rows + 1

    values = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert values.shape == (rows, len(header))
    for j, col in enumerate(columns):
        np.testing.assert_allclose(values[:, j], np.asarray(col, np.float64),
                                   rtol=NINE_DIGITS_RTOL, atol=0.0, err_msg=header[j])  # %.9g per value
    assert values[0, 1] == 0.0


def test_write_csv_with_no_rows_writes_only_the_header(tmp_path):
    path = tmp_path / "empty.csv"
    write_csv(path, ["t", "d"], [np.array([]), np.array([])])
    assert path.read_text() == "t,d\n"


def test_write_json_round_trips(tmp_path):
    data = {"a": 1, "b": [0.1, None, "x"], "c": {"d": 2.5e-7}}
    path = tmp_path / "run.json"
    write_json(path, data)
    text = path.read_text(encoding="utf-8")
    assert text.endswith("}\n")
    assert json.loads(text) == data


# ---- all or nothing -----------------------------------------------------------------------------

class _Boom(OSError):
    pass


@pytest.mark.parametrize("exception", [_Boom("disk full"), KeyboardInterrupt()], ids=["OSError", "KeyboardInterrupt"])
def test_failing_vtu_write_leaves_no_file_and_no_temporary(tmp_path, monkeypatch, exception):
    (tmp_path / "other.txt").write_text("keep")
    before = _listing(tmp_path)

    def fail(path, *args, **kwargs):
        with open(path, "wb") as f:  # a partial file, as a real failure mid-write would leave
            f.write(b"<VTKFile")
        raise exception

    monkeypatch.setattr(meshio, "write", fail)
    with pytest.raises(type(exception)):
        write_vtu(tmp_path / "frame.vtu", *_frame(4, seed=30))
    assert _listing(tmp_path) == before
    assert (tmp_path / "other.txt").read_text() == "keep"


def test_failing_write_keeps_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "frame.vtu"
    points, data = _frame(6, seed=31)
    write_vtu(path, points, data)
    old = path.read_bytes()

    def fail(*args, **kwargs):
        raise _Boom("disk full")

    monkeypatch.setattr(meshio, "write", fail)
    with pytest.raises(_Boom):
        write_vtu(path, *_frame(8, seed=32))
    assert path.read_bytes() == old
    assert _listing(tmp_path) == ["frame.vtu"]


def test_failing_csv_write_midway_leaves_no_file(tmp_path):
    (tmp_path / "profile.csv").write_text("old\n")
    # the third row cannot be formatted, after two rows went to the temporary file
    columns = [np.array([1.0, 2.0, 3.0]), [0.5, 0.25, "not a number"]]
    with pytest.raises(ValueError):
        write_csv(tmp_path / "profile.csv", ["a", "b"], columns)
    assert _listing(tmp_path) == ["profile.csv"]
    assert (tmp_path / "profile.csv").read_text() == "old\n"


def test_failing_frame_keeps_the_series_valid(tmp_path, monkeypatch):
    series = PvdSeries(tmp_path, "bar")
    series.add(0.0, *_frame(3, seed=40))
    pvd_before = series.path.read_bytes()
    listing_before = _listing(tmp_path)

    def fail(*args, **kwargs):
        raise _Boom("disk full")

    monkeypatch.setattr(meshio, "write", fail)
    with pytest.raises(_Boom):
        series.add(1e-6, *_frame(3, seed=41))
    assert series.frames == [(0.0, "bar_0000.vtu")]
    assert series.path.read_bytes() == pvd_before
    assert _listing(tmp_path) == listing_before
    np.testing.assert_array_equal(pv.get_reader(series.path).time_values, [0.0])


def test_failing_text_write_leaves_no_temporary(tmp_path, monkeypatch):
    real_open = open

    def open_then_fail(path, mode="r", *args, **kwargs):
        f = real_open(path, mode, *args, **kwargs)
        if "w" in mode:
            f.close()
            raise _Boom("disk full")
        return f

    monkeypatch.setattr("builtins.open", open_then_fail)
    with pytest.raises(_Boom):
        output.write_text(tmp_path / "run.json", "{}\n")
    monkeypatch.undo()
    assert _listing(tmp_path) == []


def test_uncompressed_frames_carry_the_same_arrays_in_more_bytes(tmp_path):
    """--frame-compression none: the same arrays, bit for bit, through meshio and pyvista, in a file
    with no compressor (ParaView reads both), and larger than the zlib one."""
    points, data = _frame(200, seed=50)
    write_vtu(tmp_path / "zlib.vtu", points, data)
    write_vtu(tmp_path / "none.vtu", points, data, "none")
    text = (tmp_path / "none.vtu").read_text()
    assert "compressor" not in text and "vtkZLibDataCompressor" in (tmp_path / "zlib.vtu").read_text()
    plain, packed = meshio.read(tmp_path / "none.vtu"), meshio.read(tmp_path / "zlib.vtu")
    for name, values in data.items():
        np.testing.assert_array_equal(plain.point_data[name], values)
        np.testing.assert_array_equal(plain.point_data[name], packed.point_data[name])
    np.testing.assert_array_equal(pv.read(tmp_path / "none.vtu").point_data["stress"], data["stress"])
    assert (tmp_path / "none.vtu").stat().st_size > (tmp_path / "zlib.vtu").stat().st_size
    with pytest.raises(ValueError, match="compression must be one of"):
        write_vtu(tmp_path / "lz4.vtu", points, data, "lz4")


def test_a_run_writes_its_frames_as_asked(tmp_path):
    from warpsph.cli import main

    out = tmp_path / "bar"
    assert main(["scenario", "bar", "--particles", "51", "--h", "0.01", "--frames", "1", "--frame-compression", "none",
                 "--device", "cpu", "--quiet", "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["parameters"]["frame_compression"] == "none"
    for frame in record["frames"]:
        assert "compressor" not in (out / frame["file"]).read_text()
