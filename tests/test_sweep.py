"""`warpsph sweep` on real Dask clusters: a local one of 2 workers and a `dask scheduler` with two
`dask worker` processes on localhost, each case a real `warpsph scenario bar` process on the CPU."""

from __future__ import annotations

import csv
import re
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from warpsph.io.params import ParameterError  # noqa: E402
from warpsph.parallel.sweep import KILL_ONCE, load_sweep, run_sweep  # noqa: E402

# a 41 x 3 x 3 bar (support 2 dx) to 1.35 L/c, just past the waves' meeting: a few seconds a
# case, damage included
SWEEP = """
scenario = "bar"
[fixed]
particles = 41
layers = 3
h = 0.01
frames = 1
device = "cpu"
end-time = 2e-5
[sweep]
velocity = [90.0, 140.0]
damage-model = ["1", "2"]
[collect]
run = ["width_half_peak", "at_0.28.width_half_peak", "particles_total"]
"""


def sweep_file(tmp_path: Path, text: str = SWEEP, name: str = "bars.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def table(directory: Path) -> list[dict]:
    with open(directory / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_grid_crosses_the_swept_lists_in_the_files_order(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path))
    assert [c.values for c in sweep.cases] == [
        {"velocity": 90.0, "damage-model": "1"}, {"velocity": 90.0, "damage-model": "2"},
        {"velocity": 140.0, "damage-model": "1"}, {"velocity": 140.0, "damage-model": "2"}]
    assert sweep.cases[0].flags == ["--particles", "41", "--layers", "3", "--h", "0.01", "--frames", "1",
                                    "--device", "cpu", "--end-time", "2e-05", "--velocity", "90.0",
                                    "--damage-model", "1"]
    assert len({c.name for c in sweep.cases}) == 4


@pytest.mark.parametrize("text, name", [
    ('scenario = "nope"', "scenario"),
    ('scenario = "bar"\n[sweep]\nvelocity = 90.0', "sweep.velocity"),
    ('scenario = "bar"\n[fixed]\nout = "x"', "out"),
    ('scenario = "bar"\n[sweep]\nvelocity = [1.0]\n[[case]]\nvelocity = 2.0', "sweep file"),
    ('scenario = "bar"\n[extra]\na = 1', "sweep file"),
])
def test_a_bad_sweep_file_is_refused_by_name(tmp_path, text, name):
    with pytest.raises(ParameterError) as error:
        load_sweep(sweep_file(tmp_path, text))
    assert error.value.name == name


def test_a_local_cluster_runs_reuses_retries_and_records_results(tmp_path, monkeypatch):
    """4 cases and one with bad input on 2 workers: every case finishes; the one killed by a
    signal on its first attempt is retried and succeeds; the bad one is recorded with exit code
    2 and not retried; a rerun reuses all of them."""
    text = SWEEP.replace("[sweep]\nvelocity = [90.0, 140.0]\ndamage-model = [\"1\", \"2\"]\n", "") + "".join(
        f'[[case]]\nname = "{name}"\nvelocity = {v}\ndamage-model = "{m}"\n'
        for name, v, m in (("slow1", 90.0, "1"), ("slow2", 90.0, "2"), ("fast1", 140.0, "1"), ("fast2", 140.0, "2"),
                           ("negative", -5.0, "1")))
    sweep = load_sweep(sweep_file(tmp_path, text))
    out = tmp_path / "out"
    monkeypatch.setenv(KILL_ONCE, "fast1")
    said = []
    rows = run_sweep(sweep, out, workers=2, retries=2, log=said.append)
    # the progress counts add up and never run more cases than the 2 workers can
    progress = [re.search(r"\[(\d+)/(\d+)\].*; (\d+) running, (\d+) queued", line) for line in said]
    progress = [tuple(int(g) for g in m.groups()) for m in progress if m]
    assert len(progress) == 5
    assert all(running <= 2 and done + running + queued == total for done, total, running, queued in progress)
    records = {r["case"]: r for r in table(out)}
    assert [r["case"] for r in table(out)] == ["slow1", "slow2", "fast1", "fast2", "negative"]
    for name in ("slow1", "slow2", "fast1", "fast2"):
        assert records[name]["status"] == "completed", records[name]
        assert float(records[name]["width_half_peak"]) > 0  # the end's damage summary, not the one at D_c = 0.28
        assert float(records[name]["at_0.28.width_half_peak"]) != float(records[name]["width_half_peak"])
        assert records[name]["particles_total"] == "369"  # 41 x 3 x 3
    assert rows["fast1"]["attempts"] == 2 and (out / "fast1" / ".killed-once").exists()  # killed, then retried
    assert rows["slow1"]["attempts"] == 1
    assert records["negative"]["status"] == "bad input" and records["negative"]["exit_code"] == "2"
    assert rows["negative"]["attempts"] == 1  # a result, not retried
    assert "velocity" in records["negative"]["message"]
    # the collected values are each case's own
    assert records["fast1"]["width_half_peak"] != records["slow1"]["width_half_peak"]

    again = run_sweep(sweep, out, workers=2, retries=2, log=lambda msg: None)
    assert all(again[name]["reused"] for name in ("slow1", "slow2", "fast1", "fast2"))
    assert [r["status"] for r in table(out)] == [r["status"] for r in records.values()]

    # warpsph plot of a collected output against a swept parameter: a line per damage model
    from warpsph.cli import main

    assert main(["plot", str(out), "--x", "velocity", "--y", "width_half_peak"]) == 0
    import matplotlib.image

    picture = matplotlib.image.imread(out / "width_half_peak_vs_velocity.png")
    assert picture.shape[0] > 300 and picture[..., :3].std() > 0.05  # drawn, not blank
    assert main(["plot", str(out), "--x", "velocity", "--y", "nonsense"]) == 2


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_running_dask_scheduler_with_two_workers_runs_the_sweep(tmp_path):
    """`dask scheduler` and two `dask worker` processes on localhost, the sweep sent with
    --scheduler through the CLI; everything is stopped at the end, whatever happens."""
    dask = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
    if dask is None:
        pytest.skip("the dask command is not installed")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    processes = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                   "--dashboard-address", ":0", "--no-show"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            processes.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1",
                                               "--no-dashboard", "--host", "127.0.0.1"],
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "remote"
        done = subprocess.run([sys.executable, "-m", "warpsph", "sweep", str(sweep_file(tmp_path)), "--out", str(out),
                               "--scheduler", address], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert [r["status"] for r in table(out)] == ["completed"] * 4
        assert "sweep: 4 bar cases on tcp://127.0.0.1" in done.stderr
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_sigint_mid_sweep_keeps_finished_cases_and_the_rerun_finishes_the_rest(tmp_path):
    """Ctrl-C while cases run: the finished ones stay whole, sweep.csv marks the others
    unfinished (or interrupted), and running the sweep again completes every case."""
    text = SWEEP.replace("end-time = 2e-5", "end-time = 6e-5").replace(
        "velocity = [90.0, 140.0]", "velocity = [90.0, 100.0, 110.0, 120.0, 130.0, 140.0]")
    path = sweep_file(tmp_path, text)
    out = tmp_path / "interrupted"
    command = [sys.executable, "-m", "warpsph", "sweep", str(path), "--out", str(out), "--workers", "2"]
    # SIGINT as a terminal's foreground job has it: a suite started in the background inherits it
    # ignored, and Python keeps an ignored SIGINT ignored
    def foreground():
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True, preexec_fn=foreground)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:  # until one case has finished and others are still to run
        if (out / "sweep.csv").exists() and 0 < sum(r["status"] == "completed" for r in table(out)) < 12:
            break
        time.sleep(0.5)
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches the whole process group
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    rows = table(out)
    finished = [r["case"] for r in rows if r["status"] == "completed"]
    assert 0 < len(finished) < 12
    assert all(r["status"] in ("completed", "unfinished") for r in rows)
    for name in finished:
        assert (out / name / "run.json").exists() and (out / name / "profile.csv").exists()

    done = subprocess.run(command, capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr
    assert [r["status"] for r in table(out)] == ["completed"] * 12
    assert done.stderr.count("(reused)") >= len(finished)


def test_a_case_interrupted_mid_run_resumes_from_its_checkpoint(tmp_path):
    """A case's process stopped by SIGINT writes a checkpoint and an 'interrupted' run.json; the
    sweep continues it with warpsph resume instead of starting over."""
    text = SWEEP.replace("end-time = 2e-5", "end-time = 3e-4").replace(
        'velocity = [90.0, 140.0]\ndamage-model = ["1", "2"]', "velocity = [90.0]")
    sweep = load_sweep(sweep_file(tmp_path, text))
    case = sweep.cases[0]
    out = tmp_path / "resume"
    case_dir = out / case.name
    case_dir.mkdir(parents=True)
    import json

    # the case started as the sweep starts it, then stopped part of the way
    (case_dir / "case.json").write_text(json.dumps({"name": case.name, "command": ["bar", *case.flags]}))
    # the signal goes once a periodic checkpoint exists, so steps have run: frame 0 alone comes
    # before the first step, whose kernel loads can outlast the signal on a cold cache
    process = subprocess.Popen([sys.executable, "-m", "warpsph", "scenario", "bar", *case.flags, "--out",
                                str(case_dir), "--quiet", "--overwrite", "--checkpoint-every", "5"],
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (case_dir / "checkpoint.npz").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    stopped_at = json.loads((case_dir / "run.json").read_text())["derived"]["steps"]

    rows = run_sweep(sweep, out, workers=1, log=lambda msg: None)
    record = json.loads((case_dir / "run.json").read_text())
    assert rows[case.name]["status"] == "completed" and record["status"] == "completed"
    assert record["resumed_from_step"] == stopped_at > 0


@pytest.mark.parametrize("study, size", [("mesh", "short"), ("ablation", "short"), ("h", "paper")])
def test_a_study_written_as_a_sweep_file_runs_the_studys_cases(tmp_path, study, size):
    """`warpsph study NAME --write-sweep FILE` gives a sweep whose cases parse to the very
    parameters of the study's cases (same names, same BarParameters)."""
    from warpsph.cli import main
    from warpsph.io.flags import parse
    from warpsph.scenarios.bar import BarParameters
    from warpsph.studies.study import study_cases

    path = tmp_path / f"{study}.toml"
    assert main(["study", study, "--size", size, "--device", "cpu", "--write-sweep", str(path)]) == 0
    sweep = load_sweep(path)
    cases = study_cases(study, size)
    assert [c.name for c in sweep.cases] == [c.name for c in cases]
    def parameters(flags):  # the bar's parameters, the device (not one of them) left out
        k = flags.index("--device")
        return parse(BarParameters, flags[:k] + flags[k + 2:])

    for written, case in zip(sweep.cases, cases):
        assert written.flags[written.flags.index("--device") + 1] == "cpu"
        expected = parameters(case.args + ["--device", "cpu", "--frames", str(case.frames)])
        assert parameters(written.flags) == expected


@pytest.mark.parametrize("shipped, args", [("mesh.toml", ["mesh", "--device", "cpu"]),
                                           ("h_cuda.toml", ["h", "--device", "cuda"])])
def test_the_shipped_study_sweep_files_are_what_the_studies_write(tmp_path, shipped, args):
    """docs/examples/sweeps/ holds the paper's mesh study (CPU) and h study (CUDA) as sweep files:
    they cannot drift from the studies' own cases."""
    from warpsph.cli import main

    path = tmp_path / shipped
    assert main(["study", *args, "--write-sweep", str(path)]) == 0
    assert path.read_text() == (Path(__file__).parents[1] / "docs" / "examples" / "sweeps" / shipped).read_text()


def test_the_example_sweep_file_loads(tmp_path):
    sweep = load_sweep(Path(__file__).parents[1] / "docs" / "examples" / "sweeps" / "bar_velocity.toml")
    assert len(sweep.cases) == 6 and sweep.swept == ["velocity", "damage-model"]


def test_a_bad_sweep_file_exits_2_with_one_line_and_writes_nothing(tmp_path):
    path = sweep_file(tmp_path, 'scenario = "bar"\n[sweep]\nvelocity = 90.0\n', name="bad.toml")
    out = tmp_path / "never"
    done = subprocess.run([sys.executable, "-m", "warpsph", "sweep", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "sweep.velocity" in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()


def test_a_worker_pins_cuda_cases_to_its_card_and_leaves_the_rest():
    from warpsph.parallel.sweep import pinned_device

    flags = ["--particles", "41", "--device", "cuda", "--layers", "3"]
    assert pinned_device(flags, 1) == ["--particles", "41", "--device", "cuda:1", "--layers", "3"]
    assert pinned_device(["--device", "cuda:0"], 1) == ["--device", "cuda:0"]  # a card the file names
    assert pinned_device(["--device", "cpu"], 1) == ["--device", "cpu"]
    assert pinned_device(flags, None) == flags  # no GPUs to pin to


def test_a_scheduler_that_does_not_answer_exits_2_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    nobody = f"tcp://127.0.0.1:{free_port()}"
    done = subprocess.run([sys.executable, "-m", "warpsph", "sweep", str(sweep_file(tmp_path)), "--out", str(out),
                           "--scheduler", nobody], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().count("\n") == 0 and "--scheduler" in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()
