"""`warpsph sweep FILE.toml`: a parameter sweep of any scenario, run on Dask distributed.

A sweep file names a scenario, the flags every case shares (``[fixed]``), the swept ones
(``[sweep]``: lists crossed as a grid, in the file's order; or explicit ``[[case]]`` tables) and
the outputs to gather (``[collect]``: keys of each case's run.json), keys being the scenario's
flag names without the dashes::

    scenario = "bar"
    [fixed]
    particles = 101
    layers = 3
    [sweep]
    velocity = [90.0, 120.0]
    damage-model = ["1", "2"]
    [collect]
    run = ["width_half_peak", "centre_time_to_0.28"]

Each case is its own ``warpsph scenario ...`` process, in its own folder under the sweep's
directory: a crash or a CUDA fault ends one case, not the worker that launched it. A case that
finished before (run.json completed or unstable, with the same flags) is reused; one that was
interrupted (run.json "interrupted", a checkpoint beside it) continues with ``warpsph resume``.

The executor is Dask distributed: a ``LocalCluster`` of one single-threaded worker per CPU core
for CPU cases or ``workers_per_gpu`` per GPU for CUDA ones (a worker pins its cases to the card
of its index), or the cluster at a scheduler's address. A case's exit code is its result: 0
finished, 2 bad input (one line on stderr), 3 unstable. Anything else (a signal, a lost worker)
is the infrastructure's failure, retried up to ``retries`` times.

Test hook: ``WARPSPH_SWEEP_KILL_ONCE=NAME`` kills case NAME's first process with SIGKILL right
after it starts (a marker file in its folder remembers it), so that the retry can be tested.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from warpsph.io.flags import EXIT_OK, EXIT_UNSTABLE, EXIT_USAGE
from warpsph.io.params import ParameterError, read_toml

RESULT_CODES = {EXIT_OK: "completed", EXIT_USAGE: "bad input", EXIT_UNSTABLE: "unstable"}
"""Exit codes that are a case's result, never retried."""
SECTIONS = {"scenario", "fixed", "sweep", "case", "collect"}
KILL_ONCE = "WARPSPH_SWEEP_KILL_ONCE"
SCHEDULER_TIMEOUT = 15
"""Seconds to wait for a scheduler to answer [s] before the sweep gives up on it."""


class InfrastructureFailure(RuntimeError):
    """A case's process ended by a signal or an unknown exit code: Dask retries the task."""


@dataclass
class SweepCase:
    """One run of a sweep."""

    name: str
    values: dict
    """The swept flags' values of this case, by flag name."""
    flags: list[str]
    """Flags of ``warpsph scenario <scenario>`` (without --out and --quiet)."""
    scenario: str | None = None
    """The case's own scenario (None: the sweep's), for a set of cases of several scenarios."""
    record: dict = field(default_factory=dict)
    """More for its case.json (a study's labels and arguments)."""


@dataclass
class Sweep:
    scenario: str
    fixed: dict
    cases: list[SweepCase]
    collect: list[str] = field(default_factory=list)
    swept: list[str] = field(default_factory=list)
    """The swept flag names, in the file's order: sweep.csv's parameter columns."""


def _flag_tokens(name: str, value) -> list[str]:
    if isinstance(value, bool):
        return [f"--{name}"] if value else []
    if isinstance(value, list):
        return [f"--{name}", *(_token(v) for v in value)]
    return [f"--{name}", _token(value)]


def _token(value) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def _case_name(values: dict) -> str:
    parts = [f"{k}-{_token(v)}" for k, v in values.items()]
    name = "_".join(parts) or "case"
    return "".join(c if c.isalnum() or c in "-_.+" else "-" for c in name)


def load_sweep(path: Path) -> Sweep:
    """The sweep file at path; ParameterError naming what is wrong with it."""
    from warpsph.core.scenario import available

    doc = read_toml(path, "sweep file")
    unknown = set(doc) - SECTIONS
    if unknown:
        raise ParameterError("sweep file", ", ".join(sorted(unknown)), f"only the sections {sorted(SECTIONS)}")
    scenario = doc.get("scenario")
    if scenario not in available():
        raise ParameterError("scenario", scenario, f"one of {sorted(available())}")
    fixed, grid, tables = doc.get("fixed", {}), doc.get("sweep", {}), doc.get("case", [])
    if grid and tables:
        raise ParameterError("sweep file", "both [sweep] and [[case]]", "one of them")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ParameterError(f"sweep.{key}", values, "a non-empty list of values")
    for key in ("out", "quiet", "overwrite"):
        if key in fixed or key in grid or any(key in t for t in tables):
            raise ParameterError(key, "in the sweep file", "left to warpsph sweep (each case has its own folder)")
    if tables:
        rows = [{k: v for k, v in t.items() if k != "name"} for t in tables]
        names = [t.get("name") or _case_name(row) for t, row in zip(tables, rows)]
        swept = list(dict.fromkeys(k for row in rows for k in row))
    else:
        swept = list(grid)
        rows = [dict(zip(swept, combo)) for combo in itertools.product(*grid.values())] if grid else [{}]
        names = [_case_name(row) for row in rows]
    if len(set(names)) != len(names):
        raise ParameterError("sweep file", "two cases with one name", "distinct cases (name them in [[case]])")
    cases = [SweepCase(name, row, [tok for k, v in {**fixed, **row}.items() for tok in _flag_tokens(k, v)])
             for name, row in zip(names, rows)]
    collect = doc.get("collect", {})
    if set(collect) - {"run"} or not all(isinstance(k, str) for k in collect.get("run", [])):
        raise ParameterError("collect", collect, "run = [keys of run.json]")
    return Sweep(scenario, fixed, cases, list(collect.get("run", [])), swept)


def _status(case_dir: Path, command: list[str]) -> str | None:
    """The status in case_dir's run.json if that folder ran this command (its case.json), else None."""
    try:
        record = json.loads((case_dir / "run.json").read_text())
        stored = json.loads((case_dir / "case.json").read_text())
    except (OSError, ValueError):
        return None
    return record.get("status") if stored.get("command") == command else None


def pinned_device(flags: list[str], gpu: int | None) -> list[str]:
    """The flags with ``--device cuda`` (no index) pinned to ``cuda:gpu`` when the worker has one."""
    if gpu is None or "--device" not in flags:
        return flags
    k = flags.index("--device") + 1
    return flags[:k] + [f"cuda:{gpu}"] + flags[k + 1:] if flags[k] == "cuda" else flags


def run_case(scenario: str, case: SweepCase, directory: str, rerun: bool, gpus: int = 0) -> dict:
    """Run (or reuse, or resume) one case in its own process; its row of sweep.csv. Runs on a
    Dask worker: an exit by a signal or an unknown code raises InfrastructureFailure (retried)."""
    scenario = case.scenario or scenario
    case_dir = Path(directory) / case.name
    command = [scenario, *case.flags]
    status = None if rerun else _status(case_dir, command)
    if status in ("completed", "unstable"):
        return {"status": status, "exit_code": None, "reused": True, "attempts": 0, "wall_time_s": 0.0}
    gpu = None
    if gpus:
        from distributed import get_worker

        name = get_worker().name
        gpu = int(name) % gpus if isinstance(name, int) or str(name).isdigit() else None
    if status == "interrupted" and (case_dir / "checkpoint.npz").exists():
        argv = ["resume", str(case_dir), "--quiet"]
    else:
        argv = ["scenario", scenario, *pinned_device(case.flags, gpu), "--out", str(case_dir), "--quiet",
                "--overwrite"]
        case_dir.mkdir(parents=True, exist_ok=True)
        (case_dir / "case.json").write_text(json.dumps({"name": case.name, "command": command, "values": case.values,
                                                        **case.record}, indent=1) + "\n")
    attempts_file = case_dir / ".attempts"  # this sweep's attempts at the case, across retries
    attempts = 1 + (int(attempts_file.read_text()) if attempts_file.exists() else 0)
    attempts_file.write_text(str(attempts))
    start = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "warpsph", *argv], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    marker = case_dir / ".killed-once"
    if os.environ.get(KILL_ONCE) == case.name and not marker.exists():
        marker.touch()
        process.send_signal(signal.SIGKILL)
    _, stderr = process.communicate()
    code = process.returncode
    if code not in RESULT_CODES:
        raise InfrastructureFailure(f"case {case.name}: exit {code}: {stderr.strip().splitlines()[-1:]}")
    attempts_file.unlink()
    return {"status": RESULT_CODES[code], "exit_code": code, "reused": False, "attempts": attempts,
            "wall_time_s": time.perf_counter() - start,
            "message": stderr.strip().splitlines()[-1] if code != EXIT_OK and stderr.strip() else ""}


SUMMARIES = ("damage", "response")
"""run.json's end-of-run summaries (the bar's, a specimen's), where a plain key is looked up first."""


def _at_path(node, path: str):
    """The value at a dotted path whose keys may hold dots themselves (at_0.28.peak_damage)."""
    if not isinstance(node, dict):
        return None
    for key in sorted(node, key=len, reverse=True):
        if path == key:
            return node[key]
        if path.startswith(key + "."):
            found = _at_path(node[key], path[len(key) + 1:])
            if found is not None:
                return found
    return None


def _lookup(record: dict, key: str):
    """run.json's value at a dotted path (at_0.28.width_half_peak); else a plain key at the top,
    then in the end-of-run summaries (width_half_peak: damage.width_half_peak), then wherever
    it is the only one of its name; None if absent or ambiguous."""
    node = _at_path(record, key)
    if node is not None and not isinstance(node, dict):
        return node
    for summary in SUMMARIES:
        value = record.get(summary, {}).get(key) if isinstance(record.get(summary), dict) else None
        if value is not None and not isinstance(value, dict):
            return value

    def find(tree):
        for k, v in tree.items():
            if isinstance(v, dict):
                yield from find(v)
            elif k == key:
                yield v

    found = list(find(record))
    return found[0] if len(found) == 1 else None


def collected(case_dir: Path, keys: list[str]) -> dict:
    """The named values of a case's run.json (None where it has none)."""
    try:
        record = json.loads((case_dir / "run.json").read_text())
    except (OSError, ValueError):
        return dict.fromkeys(keys)
    return {key: _lookup(record, key) for key in keys}


def _device_of(case: SweepCase) -> str:
    flags = case.flags
    return flags[flags.index("--device") + 1] if "--device" in flags else "cpu"


def cluster_size(sweep: Sweep, workers: int | None, workers_per_gpu: int) -> tuple[int, int]:
    """(workers, GPUs to pin to): one worker per CPU core for CPU cases; for CUDA cases
    workers_per_gpu per card of this machine (``workers`` overrides the count)."""
    cuda = any(_device_of(case).startswith("cuda") for case in sweep.cases)
    gpus = 0
    if cuda:
        import warp as wp

        gpus = wp.get_cuda_device_count()
    default = workers_per_gpu * gpus if gpus else (os.cpu_count() or 1)
    return (workers or default), gpus


def write_table(path: Path, sweep: Sweep, rows: dict) -> None:
    """sweep.csv: one row per case, in the file's order (atomically replaced)."""
    header = ["case", *sweep.swept, "status", "exit_code", "attempts", "wall_time_s", "device", *sweep.collect,
              "message"]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for case in sweep.cases:
            row = rows.get(case.name, {"status": "unfinished"})
            values = collected(path.parent / case.name, sweep.collect) if row["status"] in ("completed", "unstable") \
                else dict.fromkeys(sweep.collect)
            writer.writerow([case.name, *(_token(case.values.get(k, "")) for k in sweep.swept), row["status"],
                             "" if row.get("exit_code") is None else row["exit_code"], row.get("attempts", ""),
                             f"{row['wall_time_s']:.3f}" if "wall_time_s" in row else "", _device_of(case),
                             *("" if values[k] is None else values[k] for k in sweep.collect),
                             row.get("message", "")])
    os.replace(tmp, path)


def run_sweep(sweep: Sweep, directory: Path, scheduler: str | None = None, workers: int | None = None,
              workers_per_gpu: int = 1, retries: int = 2, rerun: bool = False, log=print,
              table: str = "sweep.csv") -> dict:
    """Run every case of a sweep on Dask and write sweep.csv after each; returns the rows by case
    name. On KeyboardInterrupt the cluster is closed, sweep.csv marks the cases that did not
    finish (a case's process, interrupted too, leaves a checkpoint that the rerun resumes), and
    the interrupt propagates."""
    from distributed import Client, LocalCluster, as_completed

    directory = Path(directory)
    table = directory / table
    rows: dict = {}
    n_workers, gpus = cluster_size(sweep, workers, workers_per_gpu)
    cluster = None if scheduler else LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                                  host="127.0.0.1", dashboard_address=None)
    try:
        client = Client(scheduler or cluster, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError) as error:
        if cluster is not None:
            cluster.close()
        raise ParameterError("--scheduler", scheduler, f"the address of a running Dask scheduler, as tcp://host:port "
                             f"(none answered within {SCHEDULER_TIMEOUT} s: {error})")
    directory.mkdir(parents=True, exist_ok=True)  # once there is a cluster to run the cases
    try:
        where = scheduler or f"a local cluster of {n_workers} worker(s)"
        log(f"sweep: {len(sweep.cases)} {sweep.scenario} cases on {where} -> {directory}")
        futures = {client.submit(run_case, sweep.scenario, case, str(directory), rerun, gpus, key=f"case-{case.name}",
                                 retries=retries, pure=False): case for case in sweep.cases}
        done = failed = 0
        for future in as_completed(futures):
            case = futures[future]
            try:
                row = future.result()
            except Exception as error:  # the infrastructure failed on every attempt
                row = {"status": "failed", "exit_code": None, "message": str(error)}
                failed += 1
            rows[case.name] = row
            done += 1
            write_table(table, sweep, rows)
            # as many run as the workers have threads; the others are queued (a worker may hold a few
            # tasks ahead: Dask counts those as processing), so done + running + queued = all cases
            running = min(sum(len(tasks) for tasks in client.processing().values()), sum(client.nthreads().values()),
                          len(sweep.cases) - done)
            reused = " (reused)" if row.get("reused") else ""
            log(f"  [{done}/{len(sweep.cases)}] {case.name}: {row['status']}{reused}; {running} running, "
                f"{len(sweep.cases) - done - running} queued, {failed} failed")
    finally:
        write_table(table, sweep, rows)
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


def plot_sweep(directory: Path, x: str, y: str, output: Path | None = None) -> Path:
    """A PNG of a collected output ``y`` against a swept parameter ``x`` from sweep.csv, one line
    per combination of the other swept parameters; ParameterError for a column it lacks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(Path(directory) / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    columns = list(rows[0]) if rows else []
    fixed_columns = {"case", "status", "exit_code", "attempts", "wall_time_s", "device", "message"}
    swept = columns[1:columns.index("status")] if "status" in columns else []
    for name, value, allowed in (("x", x, swept), ("y", y, [c for c in columns if c not in fixed_columns])):
        if value not in allowed:
            raise ParameterError(name, value, f"one of the sweep's {'swept parameters' if name == 'x' else 'columns'} "
                                 f"{allowed}")
    others = [c for c in swept if c != x]
    groups: dict = {}
    for row in rows:
        if row["status"] == "completed" and row[y] != "":
            groups.setdefault(tuple(row[c] for c in others), []).append((float(row[x]), float(row[y])))
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for key, points in sorted(groups.items()):
        points.sort()
        ax.plot([p[0] for p in points], [p[1] for p in points], "o-",
                label=", ".join(f"{c} = {v}" for c, v in zip(others, key)) or None)
    from warpsph.io.units import axis_label

    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    ax.set_title(f"{Path(directory).name}: {y} against {x} (completed cases)")
    ax.grid(alpha=0.3)
    if others:
        ax.legend(fontsize=8)
    output = Path(output) if output else Path(directory) / f"{y}_vs_{x}.png".replace("/", "-")
    fig.tight_layout()
    fig.savefig(output, dpi=120)
    plt.close(fig)
    return output


def _toml_value(tokens: list[str]) -> str:
    """A flag's value tokens as TOML: true for none, a number or string for one, a list for more."""
    def one(token: str) -> str:
        try:
            float(token)
        except ValueError:
            return json.dumps(token)
        return token if token.lower() not in ("nan", "inf", "-inf", "infinity") else json.dumps(token)

    if not tokens:
        return "true"
    return one(tokens[0]) if len(tokens) == 1 else "[" + ", ".join(one(t) for t in tokens) + "]"


def sweep_toml(scenario: str, cases: list[tuple[str, list[str]]], collect: list[str] = ()) -> str:
    """A sweep file of explicit ``[[case]]`` tables, one per (name, flags) case: what `warpsph
    study NAME --write-sweep FILE` writes, to edit and run with `warpsph sweep`."""
    lines = [f"scenario = {json.dumps(scenario)}", ""]
    for name, flags in cases:
        lines += ["[[case]]", f"name = {json.dumps(name)}"]
        key, values = None, []
        for token in [*flags, "--"]:
            if token.startswith("--"):
                if key is not None:
                    lines.append(f"{json.dumps(key)} = {_toml_value(values)}")
                key, values = token[2:], []
            else:
                values.append(token)
        lines.append("")
    if collect:
        lines += ["[collect]", "run = [" + ", ".join(json.dumps(k) for k in collect) + "]", ""]
    return "\n".join(lines)
