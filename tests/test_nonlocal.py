"""The non-locality choices of the bar (--nonlocal, --smooth-stress) through the CLI, and the
recorder of the profile at the paper's moment (the centre's D first at 0.28, or a given time)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from warpsph.cli import main
from warpsph.scenarios.bar import PROFILE_HEADER, BarParameters, build_geometry, profile_recorder

SMALL = ["--particles", "67", "--layers", "3", "--h", "6e-3", "--frames", "2", "--device", "cpu", "--quiet"]


class _Host:
    """A host array standing in for a Warp array: what the profile recorder reads is .numpy()."""

    def __init__(self, values):
        self.values = np.asarray(values)

    def numpy(self):
        return self.values

    def __getitem__(self, item):
        return _Host(self.values[item])


def _synthetic_step(geometry, t, rate):
    """A state whose damage, displacement, velocity, strain and stress are linear in t, with the
    damage peaked at the centre: D(x, t) = rate t (1 - |x| / 0.05)+."""
    x = geometry.positions[:, 0]
    shape = np.clip(1.0 - np.abs(x) / 0.05, 0.0, None)
    n = x.shape[0]
    damage = rate * t * shape
    strain = np.zeros((n, 3, 3))
    strain[:, 0, 0] = 1e3 * t * (1 + x)
    stress = 7e10 * strain
    state = SimpleNamespace(time=t, damage=_Host(damage), displacements=_Host(np.outer(t * x, [1, 0, 0])),
                            velocities=_Host(np.outer(x, [1, 0, 0]) + t))
    fields = SimpleNamespace(strain=_Host(strain), stress_pk1=_Host(stress))
    return state, fields, damage


HISTORY = SimpleNamespace(history=None)
"""Stands in for the centre's GroupHistory: its device rows."""


def _recorder(geometry, name, dt, **moment):
    return profile_recorder(geometry, name, dt, HISTORY, **moment)


def _drive(recorder, geometry, steps, dt, rate, start=1):
    history = np.zeros((steps + 1, 3))
    HISTORY.history = _Host(history)
    for n in range(start, steps + 1):
        state, fields, damage = _synthetic_step(geometry, n * dt, rate)
        history[n, 2] = damage[geometry.centre_members].mean()
        recorder.after_step(SimpleNamespace(time=state.time, step=n, state=state, fields=fields))


def test_recorder_interpolates_to_the_moment_the_centre_reaches_the_level():
    geometry = build_geometry(BarParameters(particles=41, layers=3))
    dt, rate = 1e-7, 1.0e5  # the centre's D grows by 0.01 a step: 0.28 falls between steps 28 and 29 at t = 2.8 us
    recorder = _recorder(geometry, "at_0.28", dt, level=0.28)
    _drive(recorder, geometry, 60, dt, rate)
    summary = recorder.summary()
    # crossing at t = 0.28 / rate; times are sums of steps, so to a few ulps
    assert summary["time"] == pytest.approx(0.28 / rate, rel=1e-12) and summary["interpolated"]
    assert summary["centre_damage"] == pytest.approx(0.28, rel=1e-12)  # linear in t: the interpolation is exact
    t, _, columns = recorder.captured
    *_, expected_damage = _synthetic_step(geometry, 0.28 / rate, rate)
    from warpsph.scenarios.bar import section_average

    stations = geometry.station_x.shape[0]
    np.testing.assert_allclose(columns[1], section_average(expected_damage, geometry.station, stations),
                               rtol=1e-12, atol=1e-15)  # exact for fields linear in time
    # the triangular profile D = 0.28 (1 - |x|/0.05): width above half its peak is 0.05 m
    assert summary["width_half_peak"] == pytest.approx(0.05, abs=0.2 / 41)  # the stations' linear interpolation


def test_recorder_at_a_time_and_its_checkpoint_round_trip():
    geometry = build_geometry(BarParameters(particles=41, layers=3))
    dt, rate, at = 1e-7, 1.0e4, 3.25e-6  # halfway between steps 32 and 33
    whole = _recorder(geometry, "at_time", dt, at=at)
    _drive(whole, geometry, 40, dt, rate)
    assert whole.summary()["time"] == pytest.approx(at, rel=1e-12)
    assert whole.summary()["centre_damage"] == pytest.approx(rate * at, rel=1e-12)
    # stopped after step 32 (the previous profile held), restored into a new recorder, resumed
    first = _recorder(geometry, "at_time", dt, at=at)
    _drive(first, geometry, 32, dt, rate)
    assert first.captured is None and first.previous is not None
    arrays = {k: np.asarray(v) for k, v in first.snapshot().items()}
    second = _recorder(geometry, "at_time", dt, at=at)
    second.restore(arrays)
    _drive(second, geometry, 40, dt, rate, start=33)
    np.testing.assert_array_equal(second.captured[2], whole.captured[2])
    assert second.captured[:2] == whole.captured[:2]


def test_recorder_that_never_sees_the_level_writes_nothing(tmp_path):
    geometry = build_geometry(BarParameters(particles=41, layers=3))
    recorder = _recorder(geometry, "at_0.28", 1e-7, level=0.28)
    _drive(recorder, geometry, 20, 1e-7, 1.0e5)  # D reaches 0.2 only
    assert recorder.summary() is None
    record = {}
    recorder.finish(None, SimpleNamespace(status="completed"), record, tmp_path)
    assert record == {"at_0.28": None} and not (tmp_path / "profile_at_0.28.csv").exists()


@pytest.mark.parametrize("nonlocal_average", ["strain", "energy", "none"])
def test_each_nonlocal_choice_runs_and_records_widths_and_peaks(tmp_path, nonlocal_average):
    out = tmp_path / nonlocal_average
    assert main(["scenario", "bar", *SMALL, "--nonlocal", nonlocal_average, "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["parameters"]["numerics"]["nonlocal_average"] == nonlocal_average
    damage, at = record["damage"], record["at_0.28"]
    assert damage["peak_damage"] == 1.0 and damage["peak_count"] == 1  # the centre breaks, one zone
    assert abs(damage["largest_peak_x"]) < 0.2 / 67  # at the centre, within a spacing
    assert at["centre_damage"] == pytest.approx(0.28, abs=1e-6)  # interpolated to the level
    assert at["time"] == pytest.approx(damage["centre_time_to_0.28"], rel=1e-9)  # the same moment as centre.csv's
    assert 0.0 < at["width_half_peak"] and at["peak_count"] == 1
    profile = np.genfromtxt(out / "profile_at_0.28.csv", delimiter=",", names=True)
    assert list(profile.dtype.names) == PROFILE_HEADER
    assert profile["damage"].max() == pytest.approx(0.28, abs=1e-6)


def test_local_damage_reaches_the_solver(tmp_path):
    """--nonlocal none changes the run (the kernel-level test checks what it computes). Whether it
    changes the zone's width is the ablation study's question, not an assumption to test."""
    profiles = {}
    for choice in ("strain", "none"):
        out = tmp_path / choice
        assert main(["scenario", "bar", *SMALL, "--kernel-support", "2h", "--nonlocal", choice, "--out", str(out)]) == 0
        profiles[choice] = np.genfromtxt(out / "profile_at_0.28.csv", delimiter=",", names=True)["damage"]
    assert not np.array_equal(profiles["none"], profiles["strain"])


def test_smooth_stress_changes_the_run_and_keeps_it_stable(tmp_path):
    plain, smoothed = tmp_path / "plain", tmp_path / "smoothed"
    assert main(["scenario", "bar", *SMALL, "--nonlocal", "energy", "--out", str(plain)]) == 0
    assert main(["scenario", "bar", *SMALL, "--nonlocal", "energy", "--smooth-stress", "--out", str(smoothed)]) == 0
    a = np.genfromtxt(plain / "profile.csv", delimiter=",", names=True)
    b = np.genfromtxt(smoothed / "profile.csv", delimiter=",", names=True)
    assert not np.array_equal(a["stress_xx"], b["stress_xx"])
    record = json.loads((smoothed / "run.json").read_text())
    assert record["status"] == "completed" and record["parameters"]["numerics"]["smooth_stress"] is True


@pytest.mark.parametrize("flags, message", [
    (["--nonlocal", "stress"], "--nonlocal: invalid choice: 'stress'"),
    (["--profile-at", "1"], "--profile-at must be a time in (0, "),
    (["--profile-at-damage", "1.5"], "--profile-at-damage must be a damage level in (0, 1) (got 1.5)"),
])
def test_bad_nonlocal_input_is_one_line_and_writes_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "run"
    assert main(["scenario", "bar", *SMALL, *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_nonlocal_choices_from_a_scenario_file(tmp_path):
    config = tmp_path / "case.toml"
    config.write_text('nonlocal = "energy"\nsmooth-stress = true\nprofile-at = 1.5e-5\n')
    out = tmp_path / "run"
    assert main(["scenario", "bar", *SMALL, "--config", str(config), "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    numerics = record["parameters"]["numerics"]
    assert numerics["nonlocal_average"] == "energy" and numerics["smooth_stress"] is True
    assert record["at_time"]["time"] == pytest.approx(1.5e-5, rel=1e-9)  # interpolated to the asked time
    assert (out / "profile_at_time.csv").is_file()
