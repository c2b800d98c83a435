"""The studies' short form (3 x 3 layers, N = 67-134, a few hundred steps each), through the
real `warpsph study` machinery and the same measures as docs/validation.md. The paper-size
studies are not run here (see README, 'Reproducing the paper')."""

import json
from pathlib import Path

import numpy as np
import pytest

from dataclasses import replace

from warpsph.core.analysis import PAPER_PEAK_DAMAGE, compare_models, linear_fit, load_run, measure, relative_spread
from warpsph.cli import main
from warpsph.studies.study import study_cases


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
    for name in ("mesh", "h", "models", "table1", "ablation"):
        directory = studies / name
        lines = (directory / "summary.csv").read_text().splitlines()
        header = lines[0].split(",")
        assert header[:4] == ["case", "convention", "model", "status"]
        # summary.csv holds the measures of the runs, both moments included (6 significant digits)
        first = dict(zip(header, lines[1].split(",")))
        q = measure(load_run(directory / first["case"]))
        for key in ("width_half_peak", "width_above_1e-3", "width_half_peak_at_0.28", "peak_count"):
            expected = q[key] if q[key] is not None and np.isfinite(q[key]) else np.nan
            np.testing.assert_allclose(float(first[key]), expected, rtol=1e-5)  # written with %.6g
        assert list(directory.glob("*_profiles.png")) and list(directory.glob("*_energy.png"))


GOLDEN_SUMMARIES = Path(__file__).parent / "golden" / "studies_short"


@pytest.mark.parametrize("name", sorted(p.name for p in GOLDEN_SUMMARIES.iterdir() if p.is_dir()))
def test_summaries_through_the_sweep_equal_those_of_the_study_pool(studies, name):
    """Golden comparison: every short-form study run through warpsph.parallel.sweep (Dask, a process a
    case) gives the summary.csv that the study's own process pool gave (tests/golden/studies_short/,
    written by the pool of commit 42f307d, which the sweep replaced, rewritten as the corotational
    law's stated change: docs/results/objective_law/studies_short_changes.json, and the inclusion
    study's as the interfaces' stated change: docs/results/interface/studies_short_inclusion_changes.json), cell
    for cell but the wall times: the cases are the same processes with the same arguments. Bytes hold only for the
    Warp build that
    wrote them (another compiles the kernels anew, and a width can move by a particle spacing)."""
    import warp as wp

    if (GOLDEN_SUMMARIES / "warp_version").read_text().strip() != wp.config.version:
        pytest.skip("the golden summaries come from another Warp version")
    import csv

    def cells(path):  # every cell as written, but the wall time: the machine's, not the physics'
        with open(path, newline="") as f:
            return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(f)]

    new, old = cells(studies / name / "summary.csv"), cells(GOLDEN_SUMMARIES / name / "summary.csv")
    assert new == old


def test_identical_cases_of_two_studies_run_once(studies):
    """The ablation's default bars are the mesh study's: copied, not run again, and the same."""
    for name in ("N67_support-h", "N134_support-2h", "N101_fixed-ratio"):
        mesh, ablation = studies / "mesh" / name, studies / "ablation" / f"{name}_strain"
        for file in ("profile.csv", "profile_at_0.28.csv", "centre.csv", "run.json"):
            assert (ablation / file).read_bytes() == (mesh / file).read_bytes(), (name, file)
        assert json.loads((ablation / "case.json").read_text())["name"] == f"{name}_strain"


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
    assert a > 0 and b > 0  # affine, not proportional (docs/theory_bar_problem.md, 'What a 1D prototype of the pipeline showed'): an offset set by the grid


def test_models_differ_in_damage_at_model_1s_moment(studies):
    """Both models' stresses are equal by construction (one E(D(eps))), so the test is of what the
    solver and the recorder decide: model 2's run, on its own, records its profile when its centre
    reaches the D of model 1's stiffness at 0.28 (the closed form's D2 for the strain at which
    D1 = 0.28), and that is model 1's moment; model 2 lies below model 1 wherever 0 < D1 < 1."""
    eps_t0, eps_tu = 0.022, 0.060
    eps = 1.0 / (1.0 / eps_t0 + PAPER_PEAK_DAMAGE * (1.0 / eps_tu - 1.0 / eps_t0))  # eq. (12a) solved for eps
    d2_expected = (eps - eps_t0) / (eps_tu - eps_t0)  # eq. (12b) at that strain: 0.1248
    directory = studies / "models"
    for case in study_cases("models", "short"):
        if case.labels["model"] != "2":
            continue
        assert case.labels["matched_damage"] == pytest.approx(d2_expected, rel=1e-12)
        n = case.labels["N"]
        one, two = load_run(directory / f"N{n}_model1"), load_run(directory / f"N{n}_model2")
        at1, at2 = one.moments["at_0.28"], two.moments["at_damage"]
        # each run interpolates its own D(t) linearly between two steps, and D2(D1) is not linear:
        # the moments agree to a fraction of a step
        assert abs(at2["time"] - at1["time"]) < 0.5 * one.derived["time_step"]
        centre = np.argmin(np.abs(at2["x"]))
        # the centre's D grows by ~0.03 a step near 0.28: the stations' D about the group's mean
        assert at2["damage"][centre] == pytest.approx(d2_expected, abs=0.01)
        at = compare_models(replace(one, profile=at1), replace(two, profile=at2))
        assert at["partially_damaged_stations"] > 3 and at["stations_where_model2_not_lower"] == 0
        end = compare_models(one, two)
        # equal by construction; the softening branch amplifies the float32 round-off of the two closed forms
        assert end["centre_stress_gap"] < 1e-3
        assert end["width_above_half_model2"] < end["width_above_half_model1"]


def test_ablation_local_damage_is_regularised_by_the_stencil(studies):
    """The ablation's finding, pinned in the short form (support/dx from 2 to 8): with the
    non-local average off, the widths at fixed h still agree over N (the corrected gradient's
    stencil spans the support), while with the support tied to dx they do not. At the paper's
    literal support the coarsest bar has only six neighbours and the default fails 15% too."""
    directory = studies / "ablation"
    rows = [(case, measure(load_run(directory / case.name))) for case in study_cases("ablation", "short")]
    for convention in ("h", "2h"):
        for variant in ("strain", "none"):
            group = [q for case, q in rows if case.labels["group"] == f"{variant}, support {convention}"]
            for key in ("width_half_peak", "width_above_1e-3", "width_half_peak_at_0.28", "width_above_1e-3_at_0.28"):
                assert relative_spread([q[key] for q in group]) < 0.15, (variant, convention, key)  # the paper's 15%
    for variant in ("strain", "none"):
        control = [q["width_half_peak"] for case, q in rows if case.name.endswith(f"fixed-ratio_{variant}")]
        assert control[0] > control[1] > control[2] and relative_spread(control) > 0.15  # measured: 27%
    summary = (directory / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 54 and summary[0].split(",")[:4] == ["case", "convention", "model", "status"]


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
    for section in ("## Mesh study", "## Smoothing-length study", "## Damage models", "## Table 1",
                    "## What sets the width"):
        assert section in text
    # the ablation table's numbers are the runs' measures
    q = measure(load_run(studies / "ablation" / "N101_support-2h_none"))
    row = next(line for line in text.splitlines() if line.startswith("| none | 2h | end time |"))
    assert f"{q['width_half_peak'] * 1e3:.2f}" in row.split(" | ")[3].split(" / ")
    # every figure a study made is linked, embedded or not
    for png in (studies / "mesh").glob("*.png"):
        assert f"validation/{png.name})" in text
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


def test_an_unstable_ablation_case_is_a_row_not_a_crash(studies, tmp_path):
    """A variant that makes the bar unstable leaves a run.json with status 'unstable' and no
    profile: the summary records it and the figures leave it out."""
    import shutil

    from warpsph.studies.study import summarise
    from warpsph.studies.study_figures import study_figures

    directory = tmp_path / "ablation"
    shutil.copytree(studies / "ablation", directory)
    cases = study_cases("ablation", "short")
    broken = directory / cases[0].name
    record = json.loads((broken / "run.json").read_text())
    record.update(status="unstable", failure={"step": 7, "time": 1e-6, "particle": 0, "quantity": "speed"})
    (broken / "run.json").write_text(json.dumps(record))
    (broken / "profile.csv").unlink()
    rows = summarise(cases, directory)
    assert rows[0]["status"] == "unstable" and "width_half_peak" not in rows[0]
    assert len(study_figures("ablation", cases, directory)) > 0


def test_cavity_study_short_form(studies, tmp_path):
    """warpsph study cavity --size short (`study all` ran it already: its cases are reused): a
    pore of 4 voxels under the exact far field and between grips in a box of half-width 2.5
    radii; summary.csv holds the measures of the runs, the grips' errors (recomputed from the
    final frame) come from the same code as run.json's, the figures are real PNGs, and the
    report gains the sphere section with its figures."""
    import matplotlib.image

    from warpsph.studies.study_spheres import load_sphere_run, measure_case, sphere_cases, stress_checks

    assert main(["study", "cavity", "--size", "short", "--device", "cpu", "--out", str(studies)]) == 0
    directory = studies / "cavity"
    cases = sphere_cases("cavity", "short")
    assert [c.name for c in cases] == ["a4_nu0.3_exact", "a4_nu0.3_grips_w2.5"]
    assert json.loads((directory / cases[0].name / "case.json").read_text())["scenario"] == "specimen"
    lines = (directory / "summary.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:3] == ["case", "boundary", "status"] and len(lines) == 3
    rows = {cells[0]: dict(zip(header, cells)) for cells in (line.split(",") for line in lines[1:])}
    exact, grips = (measure_case(directory / c.name) for c in cases)
    for key in ("equator_axial_max", "outside_tensor_rms", "band_sph_peak", "remote_stress"):
        np.testing.assert_allclose(float(rows[cases[0].name][key]), exact[key], rtol=1e-5)  # written with %.6g
        np.testing.assert_allclose(float(rows[cases[1].name][key]), grips[key], rtol=1e-5)
    # the frame-based measure (the grips') reproduces run.json's verification of the exact case
    run = load_sphere_run(directory / cases[0].name)
    again = stress_checks(run, run.record["verification"]["remote_stress"])
    for where in ("equator", "outside"):
        for key in ("particles", "axial_max", "axial_rms", "tensor_rms"):
            # the VTU holds the float32 stress the recorder read
            np.testing.assert_allclose(again[where][key], run.record["verification"][where][key], rtol=1e-5)
    assert exact["converged"] == 1.0 and exact["equator_axial_max"] < 0.05  # measured 2.2% at a = 4
    assert exact["band_sph_peak"] > 1.5  # the concentration is seen next to the surface (exact 2.05 on it)
    # a 2.5-radius box between grips misses the far field the exact boundary supplies
    assert grips["equator_axial_max"] > 2 * exact["equator_axial_max"]
    for png in ("cavity_nu0.3_profiles.png", "cavity_grips_profiles.png"):
        image = matplotlib.image.imread(directory / png)
        assert image.shape[0] > 300 and image.shape[1] > 800 and image.std() > 0.05  # 72 dpi, not blank
    inclusion = (studies / "inclusion" / "summary.csv").read_text().splitlines()
    assert len(inclusion) == 3 and (studies / "inclusion" / "inclusion_strain_profiles.png").is_file()
    output = tmp_path / "validation.md"
    assert main(["report", "--studies", str(studies), "--output", str(output)]) == 0
    text = output.read_text()
    assert "## Spheres in a matrix" in text and "### An elastic sphere" in text
    assert f"| a4_nu0.3_exact | 4 ({exact['radius_voxels']:.3f}) | 0.3 |" in text
    for png in ("cavity_nu0.3_profiles.png", "cavity_grips_profiles.png", "inclusion_strain_profiles.png"):
        assert f"](validation/{png})" in text and (tmp_path / "validation" / png).is_file()
