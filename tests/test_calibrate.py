"""warpsph calibrate: the twin experiment's short form (a target made by a forward run with
eps_t0 = 0.022, eps_tu = 0.060, recovered from 0.018, 0.080) and bad calibration files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from warpsph.cli import main

TWIN_TOLERANCE = 1e-2
"""The issue's bar for the twin experiment: both parameters within 1% of the target run's."""

BAR_FLAGS = """particles = 101
layers = 3
velocity = 100.0
frames = 1
device = "cpu"
"""


def calibration_file(directory: Path, fit: str = "", target: str = "", fixed: str = "") -> Path:
    fit = fit or """[fit.initial-failure-strain]
start = 0.018
bounds = [0.012, 0.028]
[fit.critical-failure-strain]
start = 0.080
bounds = [0.04, 0.12]
"""
    target = target or """[target]
file = "target/centre.csv"
columns = {stress_xx = 1.0, damage = 1.0}
time = [0.0, 1.75e-5]
"""
    path = directory / "twin.toml"
    path.write_text(f'scenario = "bar"\n[fixed]\n{BAR_FLAGS}{fixed}{fit}{target}')
    return path


@pytest.fixture(scope="module")
def target_dir(tmp_path_factory) -> Path:
    """A forward run of the bar with eps_t0 = 0.022 and eps_tu = 0.060 (the defaults): the target."""
    directory = tmp_path_factory.mktemp("twin")
    assert main(["scenario", "bar", "--particles", "101", "--layers", "3", "--velocity", "100", "--frames", "1",
                 "--initial-failure-strain", "0.022", "--critical-failure-strain", "0.060", "--device", "cpu",
                 "--quiet", "--out", str(directory / "target")]) == 0
    return directory


def test_twin_experiment_recovers_both_parameters(target_dir):
    """Through the centre's stress and damage up to 17.5 us (the centre fails near 17 us). Run as
    a user runs it, in its own process, which prints the fit's lines and none of Warp's (its
    start-up banner, a line per module loaded)."""
    out = target_dir / "calibration"
    done = subprocess.run([sys.executable, "-m", "warpsph", "calibrate", str(calibration_file(target_dir)), "--out",
                           str(out)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    printed = (done.stdout + done.stderr).splitlines()
    assert not [line for line in printed if line.startswith(("Warp ", "Module ", "   CUDA", "   Devices"))], printed
    record = json.loads((out / "calibration.json").read_text())
    fitted = record["fitted"]
    assert fitted["initial-failure-strain[bar]"] == pytest.approx(0.022, rel=TWIN_TOLERANCE)
    assert fitted["critical-failure-strain[bar]"] == pytest.approx(0.060, rel=TWIN_TOLERANCE)
    assert record["converged"] and record["misfit_fitted"] < 1e-4 * record["misfit_start"]
    rows = (out / "calibration.csv").read_text().splitlines()
    assert len(rows) == record["evaluations"] + 1 and rows[0].startswith("evaluation,misfit,")
    assert (out / "calibration.png").stat().st_size > 10_000
    fitted_run = json.loads((out / "fitted" / "run.json").read_text())
    assert fitted_run["status"] == "completed"
    assert fitted_run["parameters"]["material"]["initial_failure_strain"] == pytest.approx(0.022, rel=TWIN_TOLERANCE)


@pytest.mark.parametrize("change, named", [
    ({"fit": "[fit.poisson-ratio]\nstart = 0.1\nbounds = [0.0, 0.3]\n"}, "fit.poisson-ratio"),
    ({"fit": "[fit.initial-failure-strain]\nstart = 0.018\nbounds = [0.02, 0.03]\n"}, "fit.initial-failure-strain.start"),
    ({"target": '[target]\nfile = "target/centre.csv"\ncolumns = {force = 1.0}\n'}, "target.columns"),
    ({"target": '[target]\nfile = "target/centre.csv"\ncolumns = {damage = 1.0}\ntime = [0.0, 1.0e-3]\n'},
     "target.time"),
    ({"fixed": "stiffness = 3.0\n"}, "fixed.stiffness"),
    ({"fit": '[fit.youngs-modulus]\nstart = 7e10\nbounds = [5e10, 9e10]\nmaterial = "quartz"\n'},
     "fit.youngs-modulus.material"),
])
def test_bad_calibration_file_exits_2_with_one_line_and_writes_nothing(target_dir, capsys, change, named):
    out = target_dir / f"bad-{named}"
    code = main(["calibrate", str(calibration_file(target_dir, **change)), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and named in err[0], err
    assert not out.exists()


def test_the_calibration_document_quotes_the_committed_results():
    """docs/calibration.md's tables are what warpsph.calibration.report_calibration makes of
    docs/results/issue18/ now: a result file that changes, or a number edited by hand, fails here."""
    from warpsph.calibration.report_calibration import RESULTS, cost_table, twin_table

    text = (RESULTS.parents[1] / "calibration.md").read_text()
    assert twin_table() in text and cost_table() in text
