"""``warpsph calibrate FILE.toml``: damage parameters fitted to a measured response with the
solver's own gradients (warpsph.calibration.adjoint) and scipy's L-BFGS-B within bounds.

The calibration file::

    scenario = "bar"
    [fixed]                       # the scenario's flags, as in a sweep file (device too)
    particles = 101
    velocity = 100.0              # give the load: a derived one would move with eps_t0
    [fit.initial-failure-strain]  # initial-failure-strain, critical-failure-strain, youngs-modulus
    start = 0.018
    bounds = [0.012, 0.028]
    material = "bar"              # which material's (default: the one deformable material)
    [target]
    file = "centre.csv"           # a group history of the scenario (t and its columns), beside this file
    columns = {stress_xx = 1.0, damage = 1.0}   # fitted columns and their weights
    time = [0.0, 1.8e-5]          # optional: the rows fitted [s]
    [optimiser]
    max-iterations = 40
    tolerance = 1e-10             # L-BFGS-B's relative reduction of the misfit (ftol)
    [adjoint]
    checkpoint-every = 50         # steps between the reverse mode's stored states

The misfit is sum_c weight_c mean_rows ((model_c - target_c) / scale_c)^2 with scale_c the
target column's largest magnitude, the target
interpolated to the run's steps inside its time range. The load, dt and the step count are
those of the problem built from [fixed], and stay fixed while the parameters move. Writes
calibration.json (the fitted values, the misfit, the optimiser's message, the gradient's cost),
calibration.csv (every evaluation: misfit, values, gradient), calibration.png (target against
the start and the fitted response) and fitted/, the normal run of the fitted values.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from warpsph.calibration.adjoint import FITTABLE, AdjointRun, Parameter, Target, column_weights
from warpsph.io.params import ParameterError, read_toml

SECTIONS = {"scenario", "fixed", "fit", "target", "optimiser", "adjoint"}
FIT_KEYS = {"start", "bounds", "material"}
TARGET_KEYS = {"file", "columns", "time"}


@dataclass
class Fit:
    """One fitted parameter: its key, material (None: the one deformable), start and bounds."""

    key: str
    start: float
    low: float
    high: float
    material: str | None = None


@dataclass
class Calibration:
    """A calibration file, checked."""

    scenario: str
    fixed: dict
    fits: list[Fit]
    target_file: Path
    columns: dict
    time_range: tuple | None = None
    max_iterations: int = 40
    tolerance: float = 1e-10
    checkpoint_every: int = 50
    device: str = "cpu"
    target: dict = field(default_factory=dict)
    """The target file's columns, read: name -> float64 values ('t' included)."""


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(name, value, "a finite number")
    return float(value)


def _fit(key: str, table) -> Fit:
    if key not in FITTABLE:
        raise ParameterError(f"fit.{key}", "in the calibration file", f"one of {sorted(FITTABLE)}")
    if not isinstance(table, dict) or set(table) - FIT_KEYS or "start" not in table or "bounds" not in table:
        raise ParameterError(f"fit.{key}", table, "a table of start, bounds = [low, high] and optionally material")
    start = _number(table["start"], f"fit.{key}.start")
    bounds = table["bounds"]
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise ParameterError(f"fit.{key}.bounds", bounds, "[low, high]")
    low, high = (_number(b, f"fit.{key}.bounds") for b in bounds)
    if not 0.0 < low < high:
        raise ParameterError(f"fit.{key}.bounds", bounds, "0 < low < high")
    if not low <= start <= high:
        raise ParameterError(f"fit.{key}.start", start, f"a value inside its bounds [{low:g}, {high:g}]")
    material = table.get("material")
    if material is not None and not isinstance(material, str):
        raise ParameterError(f"fit.{key}.material", material, "a material's name")
    return Fit(key, start, low, high, material)


def read_columns(path: Path) -> dict:
    """A CSV file's columns as float64 arrays, by header name; ParameterError if it cannot be read."""
    try:
        with open(path, newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as error:
        raise ParameterError("target.file", str(path), f"a readable CSV file ({error.strerror})")
    if len(rows) < 2:
        raise ParameterError("target.file", str(path), "a CSV file with a header and rows")
    try:
        values = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=np.float64)
    except ValueError:
        raise ParameterError("target.file", str(path), "a CSV file of numbers under its header")
    return {name.strip(): values[:, k] for k, name in enumerate(rows[0])}


def load_calibration(path: Path) -> Calibration:
    """The calibration file at path, checked; ParameterError naming what is wrong."""
    from warpsph.core.scenario import available

    path = Path(path)
    doc = read_toml(path, "calibration file")
    unknown = set(doc) - SECTIONS
    if unknown:
        raise ParameterError("calibration file", ", ".join(sorted(unknown)), f"only the sections {sorted(SECTIONS)}")
    if doc.get("scenario") not in available():
        raise ParameterError("scenario", doc.get("scenario"), f"one of {sorted(available())}")
    fixed = dict(doc.get("fixed", {}))
    fits = [_fit(key, table) for key, table in doc.get("fit", {}).items()]
    if not fits:
        raise ParameterError("fit", "none", f"at least one [fit.NAME] table, NAME one of {sorted(FITTABLE)}")
    target = doc.get("target", {})
    if set(target) - TARGET_KEYS or "file" not in target or not isinstance(target.get("columns"), dict):
        raise ParameterError("target", target, "file = CSV, columns = {NAME = weight, ...} and optionally time")
    columns = {name: _number(w, f"target.columns.{name}") for name, w in target["columns"].items()}
    if not columns or min(columns.values()) < 0 or max(columns.values()) == 0:
        raise ParameterError("target.columns", target["columns"], "weights >= 0, at least one positive")
    time_range = target.get("time")
    if time_range is not None:
        if not isinstance(time_range, list) or len(time_range) != 2:
            raise ParameterError("target.time", time_range, "[start, end] in seconds")
        time_range = tuple(_number(t, "target.time") for t in time_range)
        if not 0.0 <= time_range[0] < time_range[1]:
            raise ParameterError("target.time", list(time_range), "0 <= start < end [s]")
    target_file = (path.parent / target["file"]).resolve()
    read = read_columns(target_file)
    missing = [name for name in ["t", *columns] if name not in read]
    if missing:
        raise ParameterError("target.columns", ", ".join(missing),
                             f"columns of {target_file.name}, which has {', '.join(read)}")
    optimiser, adjoint = doc.get("optimiser", {}), doc.get("adjoint", {})
    if set(optimiser) - {"max-iterations", "tolerance"} or set(adjoint) - {"checkpoint-every"}:
        raise ParameterError("optimiser/adjoint", {**optimiser, **adjoint},
                             "optimiser: max-iterations, tolerance; adjoint: checkpoint-every")
    iterations = int(_number(optimiser.get("max-iterations", 40), "optimiser.max-iterations"))
    tolerance = _number(optimiser.get("tolerance", 1e-10), "optimiser.tolerance")
    every = int(_number(adjoint.get("checkpoint-every", 50), "adjoint.checkpoint-every"))
    if iterations < 1 or tolerance <= 0 or every < 1:
        raise ParameterError("optimiser/adjoint", {**optimiser, **adjoint},
                             "max-iterations >= 1, tolerance > 0, checkpoint-every >= 1")
    device = str(fixed.pop("device", "cpu"))
    for key in ("out", "quiet", "overwrite"):
        if key in fixed:
            raise ParameterError(f"fixed.{key}", "in the calibration file", "left to warpsph calibrate")
    return Calibration(doc["scenario"], fixed, fits, target_file, columns, time_range, iterations, tolerance, every,
                       device, read)


def _flag_tokens(values: dict) -> list[str]:
    from warpsph.parallel.sweep import _flag_tokens as tokens

    return [token for key, value in values.items() for token in tokens(key, value)]


def build(calibration: Calibration, values=None):
    """(scenario, params, problem, model, sim) with the fitted parameters at values (default:
    the start values); ParameterError for flags the scenario does not take."""
    from warpsph.io import flags
    from warpsph.core import scenario as scenarios
    from warpsph.core.model import Model
    from warpsph.core.runner import Simulation

    scenario = scenarios.get(calibration.scenario)
    known = {option.key for option in flags.options(scenario.Parameters)}
    for key in calibration.fixed:
        if key not in known:
            raise ParameterError(f"fixed.{key}", "in the calibration file", f"a flag of the {scenario.name} scenario")
    try:
        params = flags.parse(scenario.Parameters, _flag_tokens(calibration.fixed))
    except flags.UsageError as error:
        raise ParameterError("fixed", str(error), "flags the scenario takes")
    problem = scenario.build(params)
    model = Model.from_problem(problem, calibration.device)
    sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit)
    return scenario, params, problem, model, sim


def group_target(calibration: Calibration, scenario, params, problem, model, sim) -> tuple[Target, list[str], int]:
    """The Target of the scenario's group history that the target file is, its fitted columns'
    names, and the steps the run needs; ParameterError where they do not match."""
    from warpsph.core.recorders import GroupHistory

    histories = [r for r in scenario.recorders(params, problem, model, sim) if isinstance(r, GroupHistory)]
    history = next((h for h in histories if h.file == calibration.target_file.name), None)
    if history is None:
        raise ParameterError("target.file", calibration.target_file.name,
                             f"one of the {scenario.name} scenario's group histories: "
                             f"{', '.join(h.file for h in histories) or 'none'}")
    columns = list(history.header[1:])
    unknown = [name for name in calibration.columns if name not in columns]
    if unknown:
        raise ParameterError("target.columns", ", ".join(unknown), f"columns of {history.file}: {', '.join(columns)}")
    t = calibration.target["t"]
    first, last = calibration.time_range or (float(t.min()), float(t.max()))
    end = sim.steps * sim.dt
    if last > end * (1 + 1e-9):
        raise ParameterError("target.time", f"[{first:.6g}, {last:.6g}] s", f"a range inside the run, [0, {end:.6g}] s "
                             "(a longer run: --end-time in [fixed])")
    if first < t.min() - 1e-9 * end or last > t.max() + 1e-9 * end:
        raise ParameterError("target.time", f"[{first:.6g}, {last:.6g}] s",
                             f"a range inside the target's times, [{t.min():.6g}, {t.max():.6g}] s")
    steps = np.arange(int(math.ceil(first / sim.dt - 1e-9)), int(math.floor(last / sim.dt + 1e-9)) + 1)
    order = np.argsort(t)
    values = np.zeros((steps.size, 3))
    weights = np.zeros(3)
    for name, weight in calibration.columns.items():
        k = columns.index(name)
        values[:, k] = np.interp(steps * sim.dt, t[order], calibration.target[name][order])
        weights[k] = weight
    target = Target(history.members.numpy().astype(np.int64), history.axis, steps, values,
                    column_weights(values, weights, steps.size))
    return target, columns, int(steps.max())


def _resolve_materials(calibration: Calibration, model) -> list[Parameter]:
    deformable = [name for name, m in model.material_table.items() if not m.rigid]
    parameters = []
    for fit in calibration.fits:
        material = fit.material
        if material is None:
            if len(deformable) != 1:
                raise ParameterError(f"fit.{fit.key}.material", "not given",
                                     f"one of the deformable materials {deformable}")
            material = deformable[0]
        if material not in deformable:
            raise ParameterError(f"fit.{fit.key}.material", material, f"one of the deformable materials {deformable}")
        parameters.append(Parameter(fit.key, material))
    return parameters


@dataclass
class Prepared:
    """A calibration whose scenario, model, parameters and target are built and checked."""

    calibration: Calibration
    scenario: object
    params: object
    problem: object
    sim: object
    run: AdjointRun
    columns: list


def prepare(calibration: Calibration) -> Prepared:
    """Build and check everything before anything is written; ParameterError naming what is wrong."""
    from warpsph.calibration.adjoint import check_supported

    scenario, params, problem, model, sim = build(calibration)
    check_supported(model)
    parameters = _resolve_materials(calibration, model)
    target, columns, steps = group_target(calibration, scenario, params, problem, model, sim)
    run = AdjointRun(model, steps, sim.dt, target, parameters, calibration.checkpoint_every)
    return Prepared(calibration, scenario, params, problem, sim, run, columns)


def calibrate(prepared: Prepared, out_dir: Path, log=print) -> dict:
    """Fit, write the results into out_dir (an existing directory) and return calibration.json's record."""
    from scipy.optimize import minimize

    from warpsph.parallel.driver import run_scenario
    from warpsph.io.output import write_json

    calibration, run, sim = prepared.calibration, prepared.run, prepared.sim
    parameters, target, steps, columns = run.parameters, run.target, run.steps, prepared.columns
    start = np.array([fit.start for fit in calibration.fits])
    names = [f"{p.key}[{p.material}]" for p in parameters]
    header = ["evaluation", "misfit", *names, *(f"d_misfit_d_{n}" for n in names), "wall_s"]
    history: list[list[float]] = []
    started = wallclock.perf_counter()
    about = provenance(run.model.device)  # the source as the fit starts (a checkout may change meanwhile)

    def objective(scaled):
        values = scaled * start
        misfit, gradient = run.gradient(values)
        history.append([len(history), misfit, *values, *gradient, wallclock.perf_counter() - started])
        _write_history(out_dir / "calibration.csv", header, history)
        log(f"evaluation {len(history)}: misfit {misfit:.6g} at " + ", ".join(
            f"{n} = {v:.6g}" for n, v in zip(names, values)))
        if not math.isfinite(misfit) or not np.all(np.isfinite(gradient)):
            raise ParameterError("fit", f"a non-finite misfit or gradient at {values.tolist()}",
                                 "bounds inside which the run stays finite")
        return misfit / scale[0], gradient * start / scale[0]

    scale = [max(run.misfit(start), 1e-300)]
    start_means = run.means.copy()
    bounds = [(fit.low / fit.start, fit.high / fit.start) for fit in calibration.fits]
    result = minimize(objective, np.ones(start.size), jac=True, method="L-BFGS-B", bounds=bounds,
                      options={"maxiter": calibration.max_iterations, "ftol": calibration.tolerance, "gtol": 1e-12})
    fitted = result.x * start
    misfit = run.misfit(fitted)
    record = {
        "scenario": calibration.scenario,
        "fitted": {n: float(v) for n, v in zip(names, fitted)},
        "start": {n: float(v) for n, v in zip(names, start)},
        "misfit_start": scale[0], "misfit_fitted": misfit,
        "iterations": int(result.nit), "evaluations": len(history), "converged": bool(result.success),
        "message": str(result.message), "target": str(calibration.target_file),
        "target_columns": calibration.columns, "steps": steps, "time_step": sim.dt,
        "gradient_cost": run.stats, "wall_time_s": wallclock.perf_counter() - started,
        **about,
    }
    _plot(out_dir / "calibration.png", target, columns, sim.dt, start_means, run.means, calibration)
    write_json(out_dir / "calibration.json", record)
    # the fitted values' normal run (the normal kernels, frames and all): what a user inspects
    problem = prepared.problem
    for parameter, value in zip(parameters, fitted):
        material = problem.materials[parameter.material]
        problem.materials[parameter.material] = dataclasses.replace(material, **{FITTABLE[parameter.key]: float(value)})
    (out_dir / "fitted").mkdir(exist_ok=True)
    log(f"calibrated in {record['wall_time_s']:.1f} s; the fitted values' run: {out_dir / 'fitted'}")
    run_scenario(prepared.scenario, prepared.params, out_dir / "fitted", calibration.device, problem=problem,
                 log=log)
    return record


def provenance(device) -> dict:
    """What a result names besides its numbers: the commit, the device and the host."""
    import os

    import warp as wp

    from warpsph.io.provenance import host_cpu, source_commit

    return {"source_commit": source_commit(), "device": str(device), "device_name": device.name,
            "host_cpu": host_cpu(), "host_cores": os.cpu_count(), "warp_version": wp.config.version}


def _write_history(path: Path, header: list[str], rows: list[list[float]]) -> None:
    from warpsph.io.output import write_csv

    table = np.asarray(rows, dtype=np.float64)
    write_csv(path, header, list(table.T))


def _plot(path: Path, target: Target, columns: list[str], dt: float, start_means, fitted_means, calibration) -> None:
    """Each fitted column over time: the target, the start's response and the fitted one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from warpsph.io.units import axis_label

    fitted_columns = [name for name in columns if name in calibration.columns]
    figure, axes = plt.subplots(1, len(fitted_columns), figsize=(5.5 * len(fitted_columns), 4), squeeze=False)
    steps = np.arange(fitted_means.shape[0])
    for axis, name in zip(axes[0], fitted_columns):
        k = columns.index(name)
        axis.plot(target.steps * dt * 1e6, target.values[:, k], "k.", markersize=3, label="target")
        axis.plot(steps * dt * 1e6, start_means[:, k], "C1--", label="start")
        axis.plot(steps * dt * 1e6, fitted_means[:, k], "C0-", label="fitted")
        axis.set_xlabel("t [us]")
        axis.set_ylabel(axis_label(name))
        axis.legend()
    figure.suptitle(f"warpsph calibrate: {calibration.target_file.name}")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
