"""The studies' short form (3 x 3 layers, N = 67-134, a few hundred steps each), through the
real `warpsph study` machinery and the same measures as docs/validation.md. The paper-size
studies are not run here (see README, 'Reproducing the paper')."""

import json

import numpy as np
import pytest

from warpsph.analysis import compare_models, linear_fit, load_run, measure, relative_spread
from warpsph.cli import main
from warpsph.study import study_cases, time_matched_cases


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    out = tmp_path_factory.mktemp("studies")
    assert main(["study", "all", "--size", "short", "--device", "cpu", "--out", str(out)]) == 0
    return out


def measured(studies, name):
    size = json.loads((studies / name / "study.json").read_text())["size"]
    return [(case, measure(load_run(studies / name / case.name))) for case in study_cases(name, size)]


def widths(rows, group, key):
    return [q[key] for case, q in rows if case.labels["group"] == group]


def test_study_writes_summary_and_figures(studies):
    for name in ("mesh", "h", "models", "table1"):
        directory = studies / name
        header = (directory / "summary.csv").read_text().splitlines()[0].split(",")
        assert header[:3] == ["case", "convention", "model"] and "width_half_peak" in header
        assert list(directory.glob("*_profiles.png")) and list(directory.glob("*_energy.png"))


def test_study_reuses_finished_cases(studies, capsys):
    assert main(["study", "table1", "--size", "short", "--device", "cpu", "--out", str(studies)]) == 0
    assert "reused" in capsys.readouterr().err


def test_mesh_independence_at_fixed_h_and_not_at_fixed_ratio(studies):
    rows = measured(studies, "mesh")
    for group in ("fixed h, support h", "fixed h, support 2h"):
        for key in ("width_half_peak", "width_above_1e-3"):
            assert relative_spread(widths(rows, group, key)) < 0.15  # the paper's claim, the 15%
    control = [q["width_half_peak"] for case, q in rows if case.name.endswith("fixed-ratio")]
    assert control[0] > control[1] > control[2]  # the zone shrinks with dx when h is tied to dx
    assert relative_spread(control) > 0.15  # and is not mesh independent (measured: 28%)


def test_width_grows_with_h(studies):
    rows = measured(studies, "h")
    for convention in ("h", "2h"):
        for key in ("width_half_peak", "width_above_1e-3"):
            w = [q[key] for case, q in rows if case.labels["convention"] == convention]
            assert np.all(np.diff(w) > 0)
    support = [case.labels["h"] for case, _ in rows if case.labels["convention"] == "h"]
    a, b = linear_fit(support, widths(rows, rows[0][0].labels["group"], "width_half_peak"))
    assert a > 0 and b > 0  # affine, not proportional (BAR.md 7): an offset set by the grid


def test_models_share_the_stress_and_differ_only_in_damage(studies):
    directory = studies / "models"
    for case in study_cases("models", "short"):
        if case.labels["model"] != "1":
            continue
        n = case.labels["N"]
        one, two = load_run(directory / f"N{n}_model1"), load_run(directory / f"N{n}_model2")
        end = compare_models(one, two)
        assert end["centre_stress_gap"] < 1e-4  # identical E(D(eps)): float32 round-off only (measured 4e-7)
        assert end["outside_displacement_gap"] < 0.02 and end["outside_stress_gap"] < 0.02  # the 2%
        for run in (one, two):
            assert measure(run)["softening_deviation"] < 0.05  # the 5% of E0 eps_t0
        at = compare_models(load_run(directory / f"N{n}_model1_at-0.28"), load_run(directory / f"N{n}_model2_at-0.28"))
        assert at["partially_damaged_stations"] > 3 and at["stations_where_model2_not_lower"] == 0
        assert at["peak_model1"] == pytest.approx(0.28, abs=0.01)  # run to the crossing time
        assert end["width_above_half_model2"] < end["width_above_half_model1"]
    assert len(time_matched_cases(directory, "short")) == 6


def test_table1_load_stays_elastic(studies):
    (case, q), = measured(studies, "table1")
    run = load_run(studies / "table1" / case.name)
    assert q["peak_damage"] == 0.0
    eps0 = run.velocity / run.wave_speed
    assert run.centre["strain_xx"][-1] == pytest.approx(2 * eps0, rel=0.05)  # the 5%


def test_report_is_generated_from_the_runs(studies, tmp_path):
    output = tmp_path / "validation.md"
    assert main(["report", "--studies", str(studies), "--output", str(output)]) == 0
    text = output.read_text()
    for section in ("## Mesh study", "## Smoothing-length study", "## Damage models", "## Table 1"):
        assert section in text
    # every figure the report links is copied beside it
    linked = [line.split("](")[1].rstrip(")") for line in text.splitlines() if line.startswith("![")]
    assert linked and all((tmp_path / path).is_file() for path in linked)


def test_tlsph_mesh_study_short_form(studies):
    """warpsph study mesh --formulation tlsph beside the ULSPH study: the same relations hold,
    and the report gains the two-column section."""
    assert main(["study", "mesh", "--size", "short", "--formulation", "tlsph", "--device", "cpu",
                 "--out", str(studies)]) == 0
    directory = studies / "mesh-tlsph"
    rows = [(case, measure(load_run(directory / case.name))) for case in study_cases("mesh", "short", "tlsph")]
    for group in ("fixed h, support h", "fixed h, support 2h"):
        for key in ("width_half_peak", "width_above_1e-3"):
            assert relative_spread(widths(rows, group, key)) < 0.15  # the paper's claim, the 15%
    assert all(case.labels["formulation"] == "tlsph" and "--formulation" in case.args for case, _ in rows)
    output = directory / "validation.md"
    assert main(["report", "--studies", str(studies), "--output", str(output)]) == 0
    assert "## Both formulations" in output.read_text()
    assert (directory / "validation" / "fig4_two_columns_support-h.png").is_file()
