"""Command line: ``warpsph scenario bar ...``, ``warpsph list``, ``warpsph --version``.

Exit codes: 0 success, 2 bad input (one line naming the value and what is allowed, nothing
written), 3 the run went unstable (frames written so far stay valid, run.json says where).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
from pathlib import Path

from warpsph import __version__
from warpsph.io.flags import (EXIT_INTERRUPTED, EXIT_OK, EXIT_UNSTABLE, EXIT_USAGE, UsageError, add_arguments, build,
                           config_defaults, number, options)
from warpsph.io.params import FORMULATIONS, ParameterError

RUN_OUTPUTS = ("run.json", "energy.csv", "checkpoint.npz")
"""What every run directory holds, besides the series and the scenario's own outputs."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit code 2; '-1e-6' is read as a
    (negative) value, not as an unknown flag, so that its range error can name it."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message):
        raise UsageError(message)


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows '(default: ...)' except where the default is None (its help text says it)."""

    def _get_help_string(self, action):
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


def _directory(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a directory (got an empty path)")
    return Path(text)


_directory.__name__ = "directory"


def _add_scenario_parser(scenarios, scenario) -> argparse.ArgumentParser:
    """The parser of one scenario: its parameters' flags, then the run options every scenario has."""
    p = scenarios.add_parser(scenario.name, help=scenario.summary, description=scenario.summary,
                             formatter_class=_Formatter)
    p.scenario = scenario
    p.parameter_options = options(scenario.Parameters)
    add_arguments(p, p.parameter_options)
    r = p.add_argument_group("run")
    r.add_argument("--device", metavar="DEVICE", default=None,
                   help="cpu, cuda or cuda:I (default: cuda if present, else cpu)")
    r.add_argument("--out", metavar="DIR", type=_directory, default=Path(f"out/{scenario.name}"),
                   help="output directory")
    r.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier run in --out")
    r.add_argument("--config", metavar="FILE", type=Path, default=None,
                   help="TOML file of these flags' values (keys as the flags without '--', a material's in its "
                   "table); flags given here win")
    r.add_argument("--quiet", action="store_true", help="no progress bar or log lines")
    r.add_argument("--checkpoint-every", metavar="STEPS", type=number("int", 0, low_open=False, integer=True),
                   default=0, help="write the whole state to DIR/checkpoint.npz every STEPS steps (0: only on "
                   "Ctrl-C/SIGTERM); continue with 'warpsph resume DIR'")
    return p


def build_parser() -> argparse.ArgumentParser:
    fmt = _Formatter
    parser = _Parser(prog="warpsph", description="SPH with energy-based damage, on NVIDIA Warp (CPU and CUDA).",
                     formatter_class=fmt)
    parser.add_argument("--version", action="version", version=f"warpsph {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.add_parser("list", help="list the scenarios", formatter_class=fmt)
    resume = commands.add_parser("resume", help="continue a run from the newest checkpoint in its directory",
                                 formatter_class=fmt)
    resume.add_argument("run_dir", metavar="DIR", type=Path, help="output directory of the interrupted run")
    resume.add_argument("--device", metavar="DEVICE", default=None, help="default: the device the run used")
    resume.add_argument("--quiet", action="store_true", help="no progress bar or log lines")
    plot = commands.add_parser("plot", help="PNG pictures of a run: a bar's profiles and centre stress-strain "
                               "curve (profiles.png); a specimen's damage on the mid-slices (damage_slices.png), "
                               "damage iso-surface (damage_isosurface.png) and response (response.png)",
                               formatter_class=fmt)
    plot.add_argument("run_dir", type=Path, help="output directory of a bar or specimen run, or of a sweep "
                      "(its sweep.csv: --x and --y)")
    plot.add_argument("--x", metavar="PARAMETER", default=None, help="sweep: the swept parameter along x")
    plot.add_argument("--y", metavar="OUTPUT", default=None, help="sweep: the collected output along y")
    plot.add_argument("--output", type=Path, default=None,
                      help="bar: the PNG to write (default: RUN_DIR/profiles.png); specimen: the directory its "
                      "PNGs go to (default: RUN_DIR)")
    plot.add_argument("--level", metavar="D", type=number("float", 0.0, high=1.0), default=0.5,
                      help="specimen: the damage of the iso-surface (one never reached: half the peak damage)")
    scenario = commands.add_parser("scenario", help="run a scenario", formatter_class=fmt)
    scenarios = scenario.add_subparsers(dest="scenario", metavar="SCENARIO", parser_class=_Parser)
    from warpsph.core.scenario import available

    parser.scenario_parsers = {name: _add_scenario_parser(scenarios, s) for name, s in available().items()}
    from warpsph.studies.study import STUDIES

    study = commands.add_parser("study", help="the paper's studies: runs, summary.csv and figures",
                                formatter_class=fmt)
    study.add_argument("name", choices=list(STUDIES) + ["all"],
                       help="; ".join(f"{k}: {v}" for k, v in STUDIES.items()) + "; all: every study")
    study.add_argument("--write-sweep", metavar="FILE.toml", type=Path, default=None,
                       help="write the study's cases as a sweep file (explicit [[case]] tables, for 'warpsph sweep') "
                       "instead of running them")
    study.add_argument("--out", type=Path, default=Path("out/study"), help="studies' root directory")
    study.add_argument("--device", default=None, help="cpu, cuda or cuda:I (default: cuda if present, else cpu)")
    study.add_argument("--jobs", type=number("int", 0, integer=True), default=None,
                       help="parallel cases on the CPU (default: one per core; on a GPU always 1)")
    study.add_argument("--rerun", action="store_true", help="rerun cases that already finished")
    study.add_argument("--formulation", choices=FORMULATIONS, default="ulsph",
                       help="ulsph (the paper's) writes out/study/<name>; tlsph writes out/study/<name>-tlsph")
    study.add_argument("--size", choices=("paper", "short", "cpu", "gpu"), default="paper",
                       help="paper: the paper's bars, and the sphere studies' largest form for the device (a = 4, 8 "
                       "voxels on the CPU, also 16 on a GPU); short: 3 x 3 layers, N = 67-134, and spheres of a = 4 "
                       "(the test suite's form); cpu, gpu: the sphere studies' a = 4, 8 and a = 4, 8, 16 on any "
                       "device (the bars of paper)")
    sweep = commands.add_parser("sweep", help="a parameter sweep of any scenario on Dask distributed (warpsph.parallel.sweep)",
                                formatter_class=fmt)
    sweep.add_argument("file", metavar="FILE.toml", type=Path, help="the sweep file: scenario, [fixed], [sweep] or "
                       "[[case]], [collect]")
    sweep.add_argument("--out", metavar="DIR", type=Path, default=None,
                       help="the sweep's directory (default: out/sweep/<file's stem>)")
    sweep.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="a running Dask scheduler (tcp://host:port) instead of a local cluster")
    sweep.add_argument("--workers", metavar="N", type=number("int", 0, integer=True), default=None,
                       help="local workers (default: one per CPU core, or --workers-per-gpu per GPU for CUDA cases)")
    sweep.add_argument("--workers-per-gpu", metavar="K", type=number("int", 0, integer=True), default=1,
                       help="local workers sharing each GPU, each pinned to its card")
    sweep.add_argument("--retries", metavar="R", type=number("int", 0, low_open=False, integer=True), default=2,
                       help="retries of a case the infrastructure failed (a signal, a lost worker); exit codes 2 "
                       "(bad input) and 3 (unstable) are results, never retried")
    sweep.add_argument("--rerun", action="store_true", help="run every case again instead of reusing finished ones")
    calibrate = commands.add_parser("calibrate", help="fit eps_t0, eps_tu or E0 to a measured response with the "
                                    "solver's gradients (warpsph.calibration.calibrate)", formatter_class=fmt)
    calibrate.add_argument("file", metavar="FILE.toml", type=Path, help="the calibration file: scenario, [fixed], "
                           "[fit.NAME], [target], [optimiser], [adjoint]")
    calibrate.add_argument("--out", metavar="DIR", type=Path, default=None,
                           help="the calibration's directory (default: out/calibrate/<file's stem>)")
    calibrate.add_argument("--overwrite", action="store_true", help="replace an earlier calibration in --out")
    bench = commands.add_parser("bench", help="time the full step of bars or grain specimens, per phase",
                                formatter_class=fmt)
    bench.add_argument("--device", metavar="DEVICE", default=None,
                       help="cpu, cuda or cuda:I (default: cuda if present, else cpu)")
    bench.add_argument("--particles-total", metavar="N", nargs="+", type=number("int", 0, integer=True),
                       default=None, help="bar sizes (default: none with --specimen-voxels, else 24k and 195k on a "
                       "CPU, 24k to 100M on a GPU)")
    bench.add_argument("--specimen-voxels", metavar="N", nargs="+", type=number("int", 0, integer=True),
                       default=None, help="edges of generated grain specimens of N^3 voxels of 1 um to time (the "
                       "COx-like claystone of 'scenario specimen --generate grains', rigid grains, pores and grips; "
                       "grains scaled down below 64 voxels; warpsph.studies.bench_specimen)")
    bench.add_argument("--h-over-dx", metavar="R", nargs="+", type=number("float", 1.2, low_open=False),
                       default=[2.5], help="support radius over particle spacing")
    bench.add_argument("--steps", metavar="S", type=number("int", 0, integer=True), default=10,
                       help="timed steps per repeat")
    bench.add_argument("--repeats", type=number("int", 0, integer=True), default=3, help="repeats (median)")
    bench.add_argument("--json", metavar="FILE", type=Path, default=None, help="write the results as JSON")
    bench.add_argument("--formulation", choices=FORMULATIONS, default="ulsph", help="which formulation to time")
    bench.add_argument("--particle-order", choices=("cell", "lattice"), default="cell",
                       help="particle numbering of the bars: hash-grid cell order (the solver's) or lattice order "
                       "(a specimen keeps the scenario's cell order)")
    bench.add_argument("--neighbour-search", choices=("table", "grid"), default="table",
                       help="table: neighbours listed in a table (the solver's); grid: every pass walks the hash grid")
    bench.add_argument("--table-skin", metavar="F", type=number("float", 0.0, low_open=False, high=0.5),
                       default=None, help="the table's skin over the support radius (default: the solver's, "
                       "0.05; 0: refilled whenever a particle moved)")
    bench.add_argument("--cuda-graph", action="store_true",
                       help="replay the step as a captured CUDA graph (ignored on a CPU)")
    bench.add_argument("--max-registers", metavar="N", type=number("int", 16, integer=True, high=255), default=None,
                       help="CUDA register cap per thread of the neighbour passes (ignored on a CPU)")
    bench.add_argument("--block-dim", metavar="T", type=number("int", 0, integer=True, high=1024), default=None,
                       help="CUDA threads per block of the neighbour passes (default: Warp's 256; ignored on a CPU)")
    bench.add_argument("--fast-math", metavar="PASS", nargs="+", choices=("none", "kinematics", "damage", "momentum"),
                       default=None, help="build these neighbour passes with CUDA fast math and the others with IEEE "
                       "maths, to measure what it buys (default: the kernels' own: momentum; none: IEEE everywhere; "
                       "ignored on a CPU)")
    bench.add_argument("--keep-subnormals", action="store_true",
                       help="CPU: leave subnormal-float arithmetic on, to measure what flushing them buys")
    report = commands.add_parser("report", help="regenerate docs/validation.md (from finished studies) or "
                                 "docs/benchmarks.md (from bench JSON files)", formatter_class=fmt)
    report.add_argument("what", nargs="?", choices=("validation", "benchmarks", "spheres"), default="validation",
                        help="which report (spheres: the sphere studies' section of validation.md on its own, "
                        "docs/validation_spheres.md)")
    report.add_argument("--studies", type=Path, default=Path("out/study"), help="studies' root directory")
    report.add_argument("--results", type=Path, default=Path("docs/results"), help="bench JSON directory")
    report.add_argument("--output", type=Path, default=None,
                        help="report to write (default: docs/validation.md or docs/benchmarks.md)")
    return parser


def init_warp_quietly() -> None:
    """wp.init() without Warp's greeting, compile lines, or the native 'no CUDA driver' warning
    (printed from C to file descriptor 2, which a machine without a GPU always shows)."""
    import tempfile

    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+") as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        for line in captured.read().splitlines():
            if line.strip() and "CUDA driver" not in line:
                print(line, file=sys.stderr)


def resolve_device(name: str | None) -> str:
    """The Warp device to run on; raises UsageError naming what is available."""
    import warp as wp

    init_warp_quietly()
    if name is None:
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    available = [str(d) for d in wp.get_devices()]
    if name == "cuda" and wp.is_cuda_available():
        return "cuda:0"
    if name not in available:
        raise UsageError(f"--device must be one of {', '.join(available)} (got {name!r})")
    return name


def output_names(scenario) -> list[str]:
    """The files a run of this scenario writes (its VTU frames aside)."""
    return [*RUN_OUTPUTS, f"{scenario.name}.pvd", *scenario.outputs]


def prepare_output_dir(out: Path, overwrite: bool, scenario) -> None:
    """Create out (and parents) for a run and prove it writable; refuse one holding another run
    unless overwrite (then remove that run's files, whichever scenario wrote them). On any
    failure, remove what was created."""
    from warpsph.parallel.driver import read_record
    from warpsph.core.scenario import available

    if out.exists() and not out.is_dir():
        raise UsageError(f"--out must be a directory (got {str(out)!r}, an existing file)")
    earlier = [scenario]
    previous = read_record(out)
    if previous is not None and previous.get("scenario") in available() and previous["scenario"] != scenario.name:
        earlier.append(available()[previous["scenario"]])
    names = list(dict.fromkeys(name for s in earlier for name in output_names(s)))
    existing = [name for name in names if (out / name).exists()]
    if existing and not overwrite:
        raise UsageError(f"--out {str(out)!r} already holds a run ({existing[0]}); pass --overwrite to replace it")
    first_new = out
    while not first_new.parent.exists() and first_new.parent != first_new:
        first_new = first_new.parent
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".warpsph-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        if created and first_new.exists():
            shutil.rmtree(first_new, ignore_errors=True)
        raise UsageError(f"--out {str(out)!r} cannot be written ({error.strerror or error})")
    if existing:
        frames = [path for s in earlier for path in out.glob(f"{s.name}_*.vtu")]
        for path in frames + [out / name for name in names]:
            if path.exists():
                path.unlink()


def scenario_parameters(parser: argparse.ArgumentParser, args, argv: list[str], from_config: dict):
    """The scenario's validated parameters; a bad value is named by its flag, or by its config key
    when the file set it and the command line did not."""
    try:
        params = build(parser.scenario.Parameters, vars(args))
        params.validate()
    except ParameterError as error:
        raise _named(error, parser, argv, from_config)
    return params


def scenario_problem(parser: argparse.ArgumentParser, params, device: str, argv: list[str], from_config: dict):
    """The scenario's problem, built on the host before anything is written (an image that cannot
    be read, a phase table that does not fit it, a body too large for the device: one line)."""
    from warpsph.core.model import check_fits

    try:
        parser.scenario.preflight(params, device)
        problem = parser.scenario.build(params)
        problem.validate()
        check_fits(problem.particle_count, problem.numerics.support_radius / problem.spacing, device)
    except ParameterError as error:
        raise _named(error, parser, argv, from_config)
    return problem


def _named(error: ParameterError, parser, argv: list[str], from_config: dict) -> UsageError:
    """The error named by its flag, or by its config key when the file set it and the command line
    did not (a name that is no flag, a phase file's key say, as it is)."""
    option = {o.dest: o for o in parser.parameter_options}.get(error.name)
    if option is None:
        return UsageError(f"{error.name} must be {error.allowed} (got {error.value!r})")
    given = any(a == option.flag or a.startswith(option.flag + "=") for a in argv)
    where = option.flag if given or error.name not in from_config else \
        f"config key {(option.table + '.' if option.table else '') + option.key!r}"
    return UsageError(f"{where} must be {error.allowed} (got {error.value!r})")


class _StopOnSignal:
    """Turns SIGINT and SIGTERM into a request the time loop checks at each step boundary."""

    def __init__(self):
        self.requested = False
        self._previous = {}

    def __call__(self) -> bool:
        return self.requested

    def __enter__(self):
        import signal

        def handler(signum, frame):
            self.requested = True

        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, handler)
        return self

    def __exit__(self, *exc):
        import signal

        for sig, previous in self._previous.items():
            signal.signal(sig, previous)


def _execute(scenario, params, out: Path, device: str, quiet: bool, checkpoint_every: int, restart=None,
             problem=None, comm=None) -> int:
    from warpsph.parallel.driver import run_scenario
    from warpsph.core.solver import InstabilityError

    root = comm is None or comm.Get_rank() == 0
    quiet = quiet or not root  # one rank speaks for the job
    log = (lambda *a, **k: None) if quiet else (lambda msg: print(msg, file=sys.stderr))
    try:
        with _StopOnSignal() as stop:
            record = run_scenario(scenario, params, out, device, progress=not quiet, log=log,
                                  checkpoint_every=checkpoint_every, restart=restart, stop_requested=stop,
                                  problem=problem, comm=comm)
    except InstabilityError as error:
        if root:
            print(f"warpsph: error: {error}; frames written so far are in {out / (scenario.name + '.pvd')}",
                  file=sys.stderr)
        return EXIT_UNSTABLE
    except ParameterError as error:  # what a decomposed run does not serve, found as it starts
        raise UsageError(str(error))
    if not root:
        return EXIT_OK
    if record["status"] == "interrupted":
        print(f"warpsph: interrupted at step {record['derived']['steps']}: checkpoint written; continue with "
              f"'warpsph resume {out}'", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not quiet:
        d = record["derived"]
        result = scenario.done(record)
        print(f"done: {d['steps']} steps of {d['particles_total']} particles in {record['loop_wall_time_s']:.2f} s "
              f"({record['particle_steps_per_s']:.3g} particle-steps/s) on {record['device']}"
              f"{'; ' + result if result else ''}; output in {out}", file=sys.stderr)
    return EXIT_OK


def _resume(args) -> int:
    from warpsph.parallel.driver import CHECKPOINT_NAME, load_checkpoint, read_record
    from warpsph.io.flags import from_record
    from warpsph.core.scenario import available

    out = args.run_dir
    record = read_record(out)
    if record is None:
        raise UsageError(f"DIR {str(out)!r} must hold a run (no readable run.json)")
    if record.get("status") == "completed":
        raise UsageError(f"DIR {str(out)!r} holds a completed run: nothing to resume")
    if not (out / CHECKPOINT_NAME).is_file():
        raise UsageError(f"DIR {str(out)!r} has no {CHECKPOINT_NAME} (run with --checkpoint-every STEPS)")
    scenario = available().get(record.get("scenario"))
    if scenario is None:
        raise UsageError(f"DIR {str(out)!r} holds a run of scenario {record.get('scenario')!r}, which this "
                         f"warpsph does not have (see 'warpsph list')")
    try:
        params = from_record(scenario.Parameters, record["parameters"])
        params.validate()
    except (TypeError, KeyError, ParameterError) as error:
        raise UsageError(f"DIR {str(out)!r}: run.json's parameters do not describe a {scenario.name} run of this "
                         f"warpsph ({error})")
    from warpsph.parallel.decomposed_simulation import rank_device, world

    comm = world()  # under mpiexec: a decomposed run resumes on any rank count (its checkpoint is the body's)
    device = rank_device(args.device, resolve_device(args.device or record["device"]), comm)
    if comm is not None:
        check_transport(device)
    restart = load_checkpoint(out)
    return _execute(scenario, params, out, device, args.quiet, int(record.get("checkpoint_every", 0)), restart,
                    comm=comm)


def check_transport(device: str) -> None:
    """UsageError where WARPSPH_HALO_TRANSPORT names a halo transport this rank cannot use."""
    from warpsph.parallel.nccl_transport import transport_name

    try:
        transport_name(device)
    except ParameterError as error:
        raise UsageError(str(error))


def _run_scenario(parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Parse a scenario's flags (after its --config file's values), check them, run it."""
    args = parser.parse_args(argv)
    from_config = {}
    if args.config is not None:
        from_config = config_defaults(parser, parser.parameter_options, args.config)
        parser.set_defaults(**from_config)
        args = parser.parse_args(argv)  # flags on the command line override the file
    params = scenario_parameters(parser, args, argv, from_config)
    from warpsph.parallel.decomposed_simulation import rank_device, world

    comm = world()  # under mpiexec or srun: the ranks of the job, else None
    device = rank_device(args.device, resolve_device(args.device), comm)
    problem = scenario_problem(parser, params, device, argv, from_config)
    if comm is not None:
        check_transport(device)
    if comm is None or comm.Get_rank() == 0:
        prepare_output_dir(args.out, args.overwrite, parser.scenario)
        for note in parser.scenario.notes(params):
            print(f"warpsph: note: {note}", file=sys.stderr)
    if comm is not None:
        comm.Barrier()  # the directory stands before any rank starts
    return _execute(parser.scenario, params, args.out, device, args.quiet, args.checkpoint_every, problem=problem,
                    comm=comm)


def _calibrate(args) -> int:
    """warpsph calibrate: everything checked before the directory is made (exit 2 with one line)."""
    from warpsph.calibration.calibrate import calibrate, load_calibration, prepare
    from warpsph.core.solver import InstabilityError

    try:
        prepared = prepare(load_calibration(args.file))
    except ParameterError as error:
        raise UsageError(str(error))
    except ModuleNotFoundError as error:
        raise UsageError(f"warpsph calibrate needs {error.name}: pip install 'warpsph[calibrate]'")
    out = args.out or Path("out/calibrate") / args.file.stem
    if (out / "calibration.json").exists() and not args.overwrite:
        raise UsageError(f"--out {str(out)!r} already holds a calibration; pass --overwrite to replace it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--out {str(out)!r} cannot be made ({error.strerror or error})")
    try:
        record = calibrate(prepared, out, log=lambda msg: print(msg, file=sys.stderr, flush=True))
    except InstabilityError as error:
        print(f"warpsph: error: {error}; the calibration stops (calibration.csv holds the evaluations so far)",
              file=sys.stderr)
        return EXIT_UNSTABLE
    except ParameterError as error:
        raise UsageError(str(error))
    print(", ".join(f"{name} = {value:.6g}" for name, value in record["fitted"].items()))
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        args = parser.parse_args(argv)
        if args.command == "scenario" and args.scenario is not None:
            return _run_scenario(parser.scenario_parsers[args.scenario], argv[argv.index(args.scenario) + 1:])
        if args.command == "list":
            from warpsph.core.scenario import available

            for name, scenario in available().items():
                print(f"{name:10s} {scenario.summary}")
            return EXIT_OK
        if args.command == "plot" and (args.run_dir / "sweep.csv").is_file():
            from warpsph.parallel.sweep import plot_sweep

            if not (args.x and args.y):
                raise UsageError("--x PARAMETER and --y OUTPUT must name what to plot from a sweep's sweep.csv")
            try:
                print(plot_sweep(args.run_dir, args.x, args.y, args.output))
            except ParameterError as error:
                raise UsageError(str(error))
            except OSError as error:
                raise UsageError(f"--output cannot be written ({error.strerror or error})")
            return EXIT_OK
        if args.command == "plot":
            from warpsph.parallel.driver import read_record

            record = read_record(args.run_dir)
            if not isinstance(record, dict):
                raise UsageError(f"run_dir {str(args.run_dir)!r} must hold a finished bar run or specimen run "
                                 f"(no readable run.json)")
            scenario = record.get("scenario", "bar")  # run.json had no scenario before there were others
            if scenario == "specimen":
                from warpsph.studies.plot_specimen import missing_input, plot_specimen_run

                missing = missing_input(args.run_dir, record)
                if missing:
                    raise UsageError(f"run_dir {str(args.run_dir)!r} must hold a finished specimen run (no {missing})")
                try:
                    lines = plot_specimen_run(args.run_dir, args.output, args.level)
                except OSError as error:
                    raise UsageError(f"--output cannot be written ({error.strerror or error})")
                print("\n".join(lines))
                return EXIT_OK
            if scenario != "bar":
                raise UsageError(f"run_dir {str(args.run_dir)!r} holds a run of scenario {scenario!r}; warpsph plot "
                                 f"draws bar and specimen runs")
            missing = [n for n in ("run.json", "profile.csv", "centre.csv") if not (args.run_dir / n).is_file()]
            if missing:
                raise UsageError(f"run_dir {str(args.run_dir)!r} must hold a finished bar run (no {missing[0]})")
            from warpsph.studies.plotting import plot_bar_run

            try:
                print(plot_bar_run(args.run_dir, args.output or args.run_dir / "profiles.png"))
            except OSError as error:
                raise UsageError(f"--output cannot be written ({error.strerror or error})")
            return EXIT_OK
        if args.command == "study":
            from warpsph.studies.study import SPECIMEN_STUDIES, STUDIES, run_study
            from warpsph.studies.study_spheres import run_sphere_study

            names = list(STUDIES) if args.name == "all" else [args.name]
            if args.write_sweep is not None:
                # the device is written into the file as given: its cases resolve it where they run
                device = args.device or "cpu"
                from warpsph.studies.study_sweep import study_sweep_file

                if len(names) != 1:
                    raise UsageError("--write-sweep writes one study's cases: name one study, not 'all'")
                try:
                    args.write_sweep.write_text(study_sweep_file(names[0], args.size, args.formulation, device))
                except OSError as error:
                    raise UsageError(f"--write-sweep cannot be written ({error.strerror or error})")
                print(args.write_sweep)
                return EXIT_OK
            device = resolve_device(args.device)
            try:
                for name in names:
                    runner = run_sphere_study if name in SPECIMEN_STUDIES else run_study
                    runner(name, args.out, device, rerun=args.rerun, jobs=args.jobs,
                           log=lambda msg: print(msg, file=sys.stderr), size=args.size, formulation=args.formulation)
            except RuntimeError as error:
                print(f"warpsph: error: {error}", file=sys.stderr)
                return EXIT_UNSTABLE
            return EXIT_OK
        if args.command == "sweep":
            from warpsph.parallel.sweep import load_sweep, run_sweep

            try:
                plan = load_sweep(args.file)
            except ParameterError as error:
                raise UsageError(str(error))
            try:
                rows = run_sweep(plan, args.out or Path("out/sweep") / args.file.stem, args.scheduler, args.workers,
                                 args.workers_per_gpu, args.retries, args.rerun,
                                 log=lambda msg: print(msg, file=sys.stderr, flush=True))
            except ParameterError as error:
                raise UsageError(str(error))
            return EXIT_OK if all(row["status"] != "failed" for row in rows.values()) else EXIT_UNSTABLE
        if args.command == "calibrate":
            return _calibrate(args)
        if args.command == "bench":
            import warp as wp

            from warpsph.studies.bench import BenchSettings, default_sizes, run_bench, write_bench
            from warpsph.core.neighbours import TABLE_SKIN

            device = resolve_device(args.device)
            edges = args.specimen_voxels or []
            sizes = args.particles_total or ([] if edges else default_sizes(wp.get_device(device)))
            settings = BenchSettings(formulation=args.formulation, particle_order=args.particle_order,
                                     neighbour_search=args.neighbour_search,
                                     table_skin=TABLE_SKIN if args.table_skin is None else args.table_skin,
                                     cuda_graph=args.cuda_graph, max_registers=args.max_registers,
                                     block_dim=args.block_dim, keep_subnormals=args.keep_subnormals,
                                     fast_math=None if args.fast_math is None else
                                     tuple(name for name in args.fast_math if name != "none"))
            try:
                time_specimen = None
                if edges:
                    from warpsph.studies.bench_specimen import bench_specimen as time_specimen
                    from warpsph.studies.bench_specimen import specimen_parameters

                    for edge in edges:  # every edge checked before any size is timed
                        specimen_parameters(edge, args.formulation)
                document = run_bench(device, sizes, args.h_over_dx, args.steps, args.repeats,
                                     log=lambda msg: print(msg, flush=True), settings=settings, specimen_voxels=edges,
                                     time_specimen=time_specimen)
            except ParameterError as error:
                if error.name != "specimen_voxels":
                    raise
                # an edge the scenario refuses or cannot pack, or a specimen too large for the device
                raise UsageError(f"--specimen-voxels must be {error.allowed} (got {error.value!r})")
            if args.json:
                print(write_bench(document, args.json))
            return EXIT_OK
        if args.command == "report":
            if args.what == "benchmarks":
                from warpsph.studies.bench import benchmark_markdown
                from warpsph.io.output import write_text

                output = args.output or Path("docs/benchmarks.md")
                write_text(output, benchmark_markdown(args.results))
                print(output)
                return EXIT_OK
            from warpsph.studies.report import write_report
            from warpsph.studies.report_spheres import write_spheres_report

            try:
                if args.what == "spheres":
                    print(write_spheres_report(args.studies, args.output or Path("docs/validation_spheres.md")))
                else:
                    print(write_report(args.studies, args.output or Path("docs/validation.md")))
            except FileNotFoundError as error:
                raise UsageError(str(error))
            return EXIT_OK
        if args.command == "resume":
            return _resume(args)
        if args.command == "scenario":
            from warpsph.core.scenario import available

            raise UsageError(f"scenario must be one of: {', '.join(available())} (see 'warpsph list')")
        parser.print_help()
        return EXIT_USAGE
    except UsageError as error:
        from warpsph.parallel.decomposed_simulation import world

        comm = world()
        if comm is None or comm.Get_rank() == 0:  # every rank of an MPI job finds it: one says it
            print(f"warpsph: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("warpsph: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
