"""`warpsph bench` on a tiny bar and a tiny grain specimen: the rows it reports are consistent
with what it timed. (Speed itself is measured by the benchmark, never asserted here.)"""

import json

import pytest

from warpsph.studies.bench import PHASES, bar_for, bench_case
from warpsph.cli import main
from warpsph.io.flags import parse
from warpsph.scenarios.specimen import SPECIMEN, SpecimenParameters


def test_bar_for_scales_the_paper_bar():
    setup = bar_for(8 * 201 * 11 * 11, 2.5)
    assert (setup.particles, setup.resolved_layers) == (402, 22)  # twice as fine in every direction
    assert setup.numerics.support_radius == pytest.approx(2.5 * setup.spacing)


def test_bench_row_is_consistent(tmp_path):
    row = bench_case(3000, 2.0, "cpu", steps=2, repeats=2, warmup=1)
    setup = bar_for(3000, 2.0)
    assert row["particles"] == setup.particles * setup.resolved_layers**2
    assert set(row["phase_time_per_step_s"]) == set(PHASES)
    assert all(t > 0 for t in row["phase_time_per_step_s"].values())
    assert row["particle_steps_per_s"] == pytest.approx(row["particles"] / row["time_per_step_s"])
    # support 2 dx on a cubic lattice: at most 32 neighbours (6 + 12 + 8 + 6), fewer at the surface
    assert 10 < row["neighbours_per_particle"] <= 32
    assert row["array_bytes_per_particle"] > 300  # state x2, fields, model: ~350 B of float32 data


def test_bench_cli_writes_json(tmp_path):
    path = tmp_path / "bench.json"
    assert main(["bench", "--device", "cpu", "--particles-total", "2000", "--steps", "1", "--repeats", "1",
                 "--json", str(path)]) == 0
    document = json.loads(path.read_text())
    assert document["device"] == "cpu" and len(document["rows"]) == 1 and document["warp_version"]


def test_benchmark_report_lists_every_row_with_its_floors(tmp_path):
    path = tmp_path / "bench_cpu_test.json"
    assert main(["bench", "--device", "cpu", "--particles-total", "2000", "--h-over-dx", "1.5", "2.5", "--steps", "1",
                 "--repeats", "1", "--json", str(path)]) == 0
    output = tmp_path / "benchmarks.md"
    assert main(["report", "benchmarks", "--results", str(tmp_path), "--output", str(output)]) == 0
    rows = [line for line in output.read_text().splitlines() if line.startswith("| 2,")]
    assert len(rows) == 2 and all(("memory" in row or "compute" in row) for row in rows)


def test_bench_times_the_default_bars_whole_run_and_reports_it(tmp_path):
    """--default-bar alone times no step case, runs the default bar once to compile and then
    --repeats times: the median of the timed loops over the run's own steps, in the report."""
    path = tmp_path / "bench_cpu_small.json"
    assert main(["bench", "--device", "cpu", "--default-bar", "--repeats", "1", "--json", str(path)]) == 0
    document = json.loads(path.read_text())
    bar = document["default_bar"]
    assert document["rows"] == [] and document["specimens"] == []
    assert bar["particles"] == 151 * 9 * 9 and bar["frames"] == 21  # the default bar, frames written
    assert len(bar["loop_wall_time_s"]) == 1 and bar["median_loop_wall_time_s"] == bar["loop_wall_time_s"][0] > 0
    assert bar["time_per_step_s"] == pytest.approx(bar["median_loop_wall_time_s"] / bar["steps"], rel=1e-12)
    output = tmp_path / "benchmarks.md"
    assert main(["report", "benchmarks", "--results", str(tmp_path), "--output", str(output)]) == 0
    assert "| `warpsph scenario bar` | 12,231 | " in output.read_text()


def test_bench_cli_times_a_grain_specimen(tmp_path):
    """A 16^3 claystone specimen (grains below 64 voxels scaled by N / 64, none smaller than the
    2.5-voxel support): its entry describes the specimen the scenario builds from the same flags."""
    path = tmp_path / "bench_cpu_specimen.json"
    assert main(["bench", "--device", "cpu", "--specimen-voxels", "16", "--steps", "2", "--repeats", "1",
                 "--json", str(path)]) == 0
    document = json.loads(path.read_text())
    assert document["rows"] == []  # no bars unless they are asked for
    (entry,) = document["specimens"]
    params = parse(SpecimenParameters, ["--generate", "grains", "--edge-voxels", "16", "--voxel-size", "1e-6",
                                        "--grain-radius-min", repr(2.5 * 1e-6), "--grain-radius-max", "6.25e-6"])
    problem = SPECIMEN.build(params)
    bodies = int(problem.body_id.max()) + 1
    assert entry["particles"] == problem.particle_count and entry["edge_voxels"] == 16
    assert entry["bodies"] == bodies > 0 and entry["rigid_particles"] == int((problem.body_id >= 0).sum())
    assert entry["time_per_step_s"] > 0 and set(entry["phase_time_per_step_s"]) == set(PHASES)
    assert entry["particle_steps_per_s"] == pytest.approx(entry["particles"] / entry["time_per_step_s"])
    assert entry["neighbours_per_particle"] > 10
    output = tmp_path / "benchmarks.md"
    assert main(["report", "benchmarks", "--results", str(tmp_path), "--output", str(output)]) == 0
    rows = [line for line in output.read_text().splitlines() if line.startswith("| 16^3 voxels |")]
    assert len(rows) == 1 and f"| {problem.particle_count:,} | {bodies} |" in rows[0]


@pytest.mark.parametrize("edge, reason", [("3", "6 to 400 voxels"), ("8", "support radius")])
def test_bench_refuses_a_specimen_edge_in_one_line(tmp_path, capsys, edge, reason):
    path = tmp_path / "bench.json"
    assert main(["bench", "--device", "cpu", "--specimen-voxels", "16", edge, "--json", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and not path.exists()  # refused before anything is timed
    (line,) = captured.err.splitlines()
    assert line.startswith("warpsph: error: --specimen-voxels must be") and reason in line
    assert line.endswith(f"(got {edge})")


def test_committed_benchmarks_md_is_what_its_result_files_give():
    """docs/benchmarks.md is generated: its tables (the decomposed runs' included) cannot drift
    from the committed result files."""
    from pathlib import Path

    from warpsph.studies.bench import benchmark_markdown

    docs = Path(__file__).resolve().parents[1] / "docs"
    assert (docs / "benchmarks.md").read_text().strip() == benchmark_markdown(docs / "results").strip()
