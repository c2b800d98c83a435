"""Dynamic relaxation's stopping rule (warpsph.core.relaxation): a relaxed run counts as static only once
the kinetic-to-elastic ratio and the out-of-balance force are both under their tolerances, and
run.json's "checks" says which held. A small pore specimen held at the closed-form displacement
(12^3 voxels, radius 3) is relaxed with each criterion made out of reach in turn."""

import json

import numpy as np
import pytest

from warpsph.cli import main

PORE = ["scenario", "specimen", "--generate", "cavity", "--edge-voxels", "12", "--radius-voxels", "3", "--boundary",
        "exact", "--relax", "--hold-transits", "12", "--frames", "1", "--device", "cpu", "--quiet"]


def relaxed(tmp_path, name, *args):
    out = tmp_path / name
    assert main([*PORE, *args, "--out", str(out)]) == 0
    rows = np.genfromtxt(out / "relaxation.csv", delimiter=",", names=True)
    return json.loads((out / "run.json").read_text()), rows


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("relaxation")
    return {"both": relaxed(tmp, "both"),
            "force_out_of_reach": relaxed(tmp, "force", "--relax-force-tolerance", "1e-12"),
            "kinetic_out_of_reach": relaxed(tmp, "kinetic", "--relax-tolerance", "1e-30")}


def test_a_run_whose_force_is_out_of_balance_goes_on_though_it_is_at_rest(runs):
    record, rows = runs["force_out_of_reach"]
    # the kinetic criterion alone would have stopped it at this row
    assert (rows["kinetic_over_elastic"] < record["relaxation"]["tolerance"]).any()
    assert not record["relaxation"]["converged"]
    checks = record["checks"]
    assert checks["relaxation_kinetic_over_elastic"]["held"] and not checks["relaxation_force_residual"]["held"]
    assert record["derived"]["steps"] == record["derived"]["steps_planned"]  # ran to its end


def test_a_run_in_balance_but_moving_goes_on(runs):
    record, rows = runs["kinetic_out_of_reach"]
    assert (rows["force_residual"] < record["relaxation"]["force_tolerance"]).any()
    assert not record["relaxation"]["converged"]
    assert not record["checks"]["relaxation_kinetic_over_elastic"]["held"]


def test_a_run_stops_at_the_first_check_where_both_hold(runs):
    record, rows = runs["both"]
    relaxation = record["relaxation"]
    assert relaxation["converged"]
    both = (rows["kinetic_over_elastic"] < relaxation["tolerance"]) & (rows["force_residual"] <
                                                                      relaxation["force_tolerance"])
    assert both[-1] and not both[:-1].any()  # the last row written is the first where both hold
    assert all(check["held"] for check in record["checks"].values())
    # the stop came before the hold's end: the rule, not the clock, ended the run
    assert record["derived"]["steps"] < record["derived"]["steps_planned"]


def test_a_grain_specimen_is_relaxed_by_the_same_rule(tmp_path):
    """--relax on a voxel specimen (generated grains, grips) monitors and stops by the same rule
    as the closed-form shapes: relaxation.csv, and run.json's record and checks (loaded fast: the
    rule is checked, not the response)."""
    out = tmp_path / "grains"
    assert main(["scenario", "specimen", "--generate", "grains", "--edge-voxels", "16", "--voxel-size", "1e-6",
                 "--grain-radius-min", "2.5e-6", "--grain-radius-max", "6.25e-6", "--relax", "--frames", "1",
                 "--strain-rate", "4e4", "--ramp-transits", "1",
                 "--device", "cpu", "--quiet", "--out", str(out)]) == 0
    record = json.loads((out / "run.json").read_text())
    rows = np.genfromtxt(out / "relaxation.csv", delimiter=",", names=True)
    assert rows.size > 0 and record["relaxation"]["force_tolerance"] == 1e-3
    assert set(record["checks"]) == {"relaxation_kinetic_over_elastic", "relaxation_force_residual"}
