"""Command line: ``warpsph scenario bar ...``, ``warpsph list``, ``warpsph --version``.

Exit codes: 0 success, 2 bad input (one line naming the value and what is allowed, nothing
written), 3 the run went unstable (frames written so far stay valid, run.json says where).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import sys
from pathlib import Path

from warpsph import __version__
from warpsph.params import (DAMAGE_MODELS, FORMULATIONS, KERNEL_SUPPORTS, MOMENTUM_FORMS, NONLOCAL_AVERAGES, BarSetup,
                            Material, Numerics, ParameterError)

EXIT_OK, EXIT_USAGE, EXIT_UNSTABLE, EXIT_INTERRUPTED = 0, 2, 3, 130
OUTPUT_NAMES = ("run.json", "profile.csv", "centre.csv", "energy.csv", "bar.pvd", "checkpoint.npz",
                "profile_at_0.28.csv", "profile_at_time.csv")


class UsageError(Exception):
    """Bad input detected by the CLI; the message is printed as one line."""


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


# parameter names of warpsph.params -> the flags that set them, for error messages
FLAGS = {"particles": "--particles", "layers": "--layers", "velocity": "--velocity", "end_time": "--end-time",
         "frames": "--frames", "h": "--h", "kernel_support": "--kernel-support", "damage_model": "--damage-model",
         "courant": "--courant", "viscosity_alpha": "--viscosity", "hourglass": "--hourglass", "xsph": "--xsph",
         "momentum_form": "--momentum-form", "youngs_modulus": "--youngs-modulus", "density": "--density",
         "poisson_ratio": "--poisson-ratio", "initial_failure_strain": "--initial-failure-strain",
         "critical_failure_strain": "--critical-failure-strain", "checkpoint_every": "--checkpoint-every", "formulation": "--formulation",
         "nonlocal_average": "--nonlocal", "smooth_stress": "--smooth-stress", "profile_time": "--profile-at"}


def _number(kind, low=None, low_open=True, integer=False, high=None):
    """An argparse type: a number (finite, optionally bounded below and above); argparse names the flag."""
    def parse(text):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {'an integer' if integer else 'a number'} (got {text!r})")
        if not integer and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite (got {text!r})")
        if low is not None and (value <= low if low_open else value < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if low_open else '>='} {low} (got {text!r})")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be <= {high} (got {text!r})")
        return value

    parse.__name__ = kind
    return parse


def _directory(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a directory (got an empty path)")
    return Path(text)


def _add_bar_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("bar")
    g.add_argument("--particles", metavar="N", type=_number("int", 0, integer=True), default=151,
                   help="particles along x (the paper: 101, 151, 201)")
    g.add_argument("--layers", metavar="M", type=_number("int", 0, integer=True), default=None,
                   help="layers across y and z (default: 5/9/11 for 101/151/201, else ~10 mm)")
    g.add_argument("--velocity", metavar="M_PER_S", type=_number("float", 0.0, low_open=False), default=None,
                   help="end velocity [m/s] (default: 0.75 eps_t0 c = 111.5 m/s; Table 1's 7 m/s stays elastic)")
    g.add_argument("--end-time", metavar="SECONDS", type=_number("float", 0.0), default=None,
                   help="simulated time [s] (default: 1.5 L/c = 22.2 us)")
    g.add_argument("--frames", metavar="K", type=_number("int", 0, integer=True), default=20,
                   help="VTU frames after t = 0")
    g.add_argument("--profile-at", metavar="SECONDS", type=_number("float", 0.0), default=None,
                   help="also write profile_at_time.csv, the profile at this time [s] (the profile when the "
                   "centre's D first reaches 0.28 is always written, as profile_at_0.28.csv)")
    m = p.add_argument_group("material (defaults: the paper's Table 1)")
    m.add_argument("--youngs-modulus", metavar="PA", type=_number("float", 0.0), default=70.8e9,
                   help="Young's modulus E0 [Pa]")
    m.add_argument("--density", metavar="KG_PER_M3", type=_number("float", 0.0), default=1550.0,
                   help="mass density rho0 [kg/m^3]")
    m.add_argument("--poisson-ratio", metavar="NU", type=_number("float"), default=0.0,
                   help="Poisson's ratio [-], in (-1, 0.5)")
    m.add_argument("--initial-failure-strain", metavar="EPS", type=_number("float", 0.0), default=0.022,
                   help="eps_t0, where damage starts [-]")
    m.add_argument("--critical-failure-strain", metavar="EPS", type=_number("float", 0.0), default=0.060,
                   help="eps_tu, where the stress reaches zero [-]")
    n = p.add_argument_group("numerics")
    n.add_argument("--h", metavar="METRES", type=_number("float", 0.0), default=2.5e-3, help="smoothing length h of eq. (4) [m]")
    n.add_argument("--kernel-support", choices=KERNEL_SUPPORTS, default="h",
                   help="support radius: h (eq. 4 as written) or 2h (the reference study's convention)")
    n.add_argument("--damage-model", choices=DAMAGE_MODELS, default="1",
                   help="1: eq. (12a), 2: eq. (12b), none: elastic")
    n.add_argument("--courant", type=_number("float", 0.0), default=0.2, help="dt = C dx / c")
    n.add_argument("--viscosity", type=_number("float", 0.0, low_open=False), default=0.5,
                   help="linear artificial viscosity alpha (0: off)")
    n.add_argument("--hourglass", type=_number("float", 0.0, low_open=False), default=1.0,
                   help="hourglass-control strength gamma (0: off)")
    n.add_argument("--xsph", type=_number("float", 0.0, low_open=False), default=0.5,
                   help="XSPH coefficient (0: off)")
    n.add_argument("--momentum-form", choices=MOMENTUM_FORMS, default="variational", help="momentum balance form")
    n.add_argument("--formulation", choices=FORMULATIONS, default="ulsph",
                   help="ulsph: updated-Lagrangian (the paper's); tlsph: total-Lagrangian (the reference study's)")
    n.add_argument("--nonlocal", dest="nonlocal_average", choices=NONLOCAL_AVERAGES, default="strain",
                   help="what eq. (8)'s kernel average acts on: strain (the tensile equivalent strain), energy "
                   "(the energy release Y of eq. 8c, as the paper writes it) or none (local damage)")
    n.add_argument("--smooth-stress", action="store_true",
                   help="eq. (8b): replace the stress by its kernel average before the momentum balance")
    r = p.add_argument_group("run")
    r.add_argument("--device", metavar="DEVICE", default=None,
                   help="cpu, cuda or cuda:I (default: cuda if present, else cpu)")
    r.add_argument("--out", metavar="DIR", type=_directory, default=Path("out/bar"), help="output directory")
    r.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier run in --out")
    r.add_argument("--config", metavar="FILE", type=Path, default=None,
                   help="TOML file of these flags' values (keys as the flags without '--'); flags given here win")
    r.add_argument("--quiet", action="store_true", help="no progress bar or log lines")
    r.add_argument("--checkpoint-every", metavar="STEPS", type=_number("int", 0, low_open=False, integer=True),
                   default=0, help="write the whole state to DIR/checkpoint.npz every STEPS steps (0: only on "
                   "Ctrl-C/SIGTERM); continue with 'warpsph resume DIR'")


def build_parser() -> argparse.ArgumentParser:
    fmt = _Formatter
    parser = _Parser(prog="warpsph", description="SPH with energy-based damage, on NVIDIA Warp (CPU and CUDA).",
                     formatter_class=fmt)
    parser.add_argument("--version", action="version", version=f"warpsph {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.add_parser("list", help="list the scenarios", formatter_class=fmt)
    resume = commands.add_parser("resume", help="continue a bar run from the newest checkpoint in its directory",
                                 formatter_class=fmt)
    resume.add_argument("run_dir", metavar="DIR", type=Path, help="output directory of the interrupted run")
    resume.add_argument("--device", metavar="DEVICE", default=None, help="default: the device the run used")
    resume.add_argument("--quiet", action="store_true", help="no progress bar or log lines")
    plot = commands.add_parser("plot", help="PNG of a bar run's profiles and centre stress-strain curve",
                               formatter_class=fmt)
    plot.add_argument("run_dir", type=Path, help="output directory of a bar run")
    plot.add_argument("--output", type=Path, default=None, help="PNG to write (default: RUN_DIR/profiles.png)")
    scenario = commands.add_parser("scenario", help="run a scenario", formatter_class=fmt)
    scenarios = scenario.add_subparsers(dest="scenario", metavar="SCENARIO", parser_class=_Parser)
    bar = scenarios.add_parser("bar", help="the dynamically pulled strain-softening bar", formatter_class=fmt)
    _add_bar_arguments(bar)
    parser.bar_parser = bar
    from warpsph.study import STUDIES

    study = commands.add_parser("study", help="the paper's studies: runs, summary.csv and figures",
                                formatter_class=fmt)
    study.add_argument("name", choices=list(STUDIES) + ["all"],
                       help="; ".join(f"{k}: {v}" for k, v in STUDIES.items()) + "; all: every study")
    study.add_argument("--out", type=Path, default=Path("out/study"), help="studies' root directory")
    study.add_argument("--device", default=None, help="cpu, cuda or cuda:I (default: cuda if present, else cpu)")
    study.add_argument("--jobs", type=_number("int", 0, integer=True), default=None,
                       help="parallel cases on the CPU (default: one per core; on a GPU always 1)")
    study.add_argument("--rerun", action="store_true", help="rerun cases that already finished")
    study.add_argument("--formulation", choices=FORMULATIONS, default="ulsph",
                       help="ulsph (the paper's) writes out/study/<name>; tlsph writes out/study/<name>-tlsph")
    study.add_argument("--size", choices=("paper", "short"), default="paper",
                       help="paper: the paper's bars; short: 3 x 3 layers, N = 67-134 (the test suite's form)")
    bench = commands.add_parser("bench", help="time the full step of the bar pipeline, per phase",
                                formatter_class=fmt)
    bench.add_argument("--device", metavar="DEVICE", default=None,
                       help="cpu, cuda or cuda:I (default: cuda if present, else cpu)")
    bench.add_argument("--particles-total", metavar="N", nargs="+", type=_number("int", 0, integer=True),
                       default=None, help="bar sizes (default: 24k and 195k on a CPU, 24k to 100M on a GPU)")
    bench.add_argument("--h-over-dx", metavar="R", nargs="+", type=_number("float", 1.2, low_open=False),
                       default=[2.5], help="support radius over particle spacing")
    bench.add_argument("--steps", metavar="S", type=_number("int", 0, integer=True), default=10,
                       help="timed steps per repeat")
    bench.add_argument("--repeats", type=_number("int", 0, integer=True), default=3, help="repeats (median)")
    bench.add_argument("--json", metavar="FILE", type=Path, default=None, help="write the results as JSON")
    bench.add_argument("--formulation", choices=FORMULATIONS, default="ulsph", help="which formulation to time")
    bench.add_argument("--particle-order", choices=("cell", "lattice"), default="cell",
                       help="particle numbering: hash-grid cell order (the solver's) or lattice order")
    bench.add_argument("--neighbour-search", choices=("table", "grid"), default="table",
                       help="table: neighbours listed in a table (the solver's); grid: every pass walks the hash grid")
    bench.add_argument("--table-skin", metavar="F", type=_number("float", 0.0, low_open=False, high=0.5),
                       default=None, help="the table's skin over the support radius (default: the solver's, "
                       "0.05; 0: refilled whenever a particle moved)")
    bench.add_argument("--cuda-graph", action="store_true",
                       help="replay the step as a captured CUDA graph (ignored on a CPU)")
    bench.add_argument("--max-registers", metavar="N", type=_number("int", 16, integer=True, high=255), default=None,
                       help="CUDA register cap per thread of the neighbour passes (ignored on a CPU)")
    bench.add_argument("--block-dim", metavar="T", type=_number("int", 0, integer=True, high=1024), default=None,
                       help="CUDA threads per block of the neighbour passes (default: Warp's 256; ignored on a CPU)")
    bench.add_argument("--keep-subnormals", action="store_true",
                       help="CPU: leave subnormal-float arithmetic on, to measure what flushing them buys")
    report = commands.add_parser("report", help="regenerate docs/validation.md (from finished studies) or "
                                 "docs/benchmarks.md (from bench JSON files)", formatter_class=fmt)
    report.add_argument("what", nargs="?", choices=("validation", "benchmarks"), default="validation",
                        help="which report")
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


def prepare_output_dir(out: Path, overwrite: bool) -> None:
    """Create out (and parents) for a run and prove it writable; refuse one holding another run
    unless overwrite (then remove that run's files). On any failure, remove what was created."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out must be a directory (got {str(out)!r}, an existing file)")
    existing = [name for name in OUTPUT_NAMES if (out / name).exists()]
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
        for path in list(out.glob("bar_*.vtu")) + [out / name for name in OUTPUT_NAMES]:
            if path.exists():
                path.unlink()


def apply_config(bar_parser: argparse.ArgumentParser, path: Path) -> None:
    """Read a TOML scenario file and make its values the bar parser's defaults, each checked by
    the flag's own type and choices, so the file and the command line share one validation."""
    import tomllib

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise UsageError(f"--config {str(path)!r} cannot be read ({error.strerror or error})")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise UsageError(f"--config {str(path)!r} is not valid TOML ({error})")
    actions = {a.option_strings[0][2:]: a for a in bar_parser._actions
               if a.option_strings and a.option_strings[0].startswith("--") and a.dest not in ("help", "config")}
    defaults = {}
    for key, value in data.items():
        action = actions.get(key) or actions.get(key.replace("_", "-"))
        if action is None:
            raise UsageError(f"config key {key!r} is unknown (allowed: {', '.join(sorted(actions))})")
        if action.nargs == 0:  # a switch
            if not isinstance(value, bool):
                raise UsageError(f"config key {key!r} must be true or false (got {value!r})")
            defaults[action.dest] = value
            continue
        if isinstance(value, (bool, dict, list)) or (action.type is not None and isinstance(value, str)
                                                      and action.type not in (Path, _directory)):
            kind = "a path" if action.type in (Path, _directory) else "a number" if action.type else "a string"
            raise UsageError(f"config key {key!r} must be {kind} (got {value!r})")
        try:
            converted = action.type(str(value)) if action.type is not None else str(value)
        except argparse.ArgumentTypeError as error:
            raise UsageError(f"config key {key!r} {error}")
        if action.choices is not None and converted not in action.choices:
            raise UsageError(f"config key {key!r} must be one of {', '.join(map(str, action.choices))} (got {value!r})")
        defaults[action.dest] = converted
    bar_parser.set_defaults(**defaults)


def _bar_setup(args) -> BarSetup:
    numerics = Numerics(smoothing_length=args.h, kernel_support=args.kernel_support, damage_model=args.damage_model,
                        courant=args.courant, viscosity_alpha=args.viscosity, hourglass=args.hourglass, xsph=args.xsph,
                        momentum_form=args.momentum_form, formulation=args.formulation,
                        nonlocal_average=args.nonlocal_average, smooth_stress=args.smooth_stress)
    material = Material(youngs_modulus=args.youngs_modulus, density=args.density, poisson_ratio=args.poisson_ratio,
                        initial_failure_strain=args.initial_failure_strain,
                        critical_failure_strain=args.critical_failure_strain)
    setup = BarSetup(particles=args.particles, layers=args.layers, velocity=args.velocity, end_time=args.end_time,
                     frames=args.frames, profile_time=args.profile_at, material=material, numerics=numerics)
    setup.validate()
    return setup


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


def _execute_bar(setup, out: Path, device: str, quiet: bool, checkpoint_every: int, restart=None) -> int:
    from warpsph.scenarios.bar import run_bar
    from warpsph.solver import InstabilityError

    log = (lambda *a, **k: None) if quiet else (lambda msg: print(msg, file=sys.stderr))
    try:
        with _StopOnSignal() as stop:
            record = run_bar(setup, out, device, progress=not quiet, log=log, checkpoint_every=checkpoint_every,
                             restart=restart, stop_requested=stop)
    except InstabilityError as error:
        print(f"warpsph: error: {error}; frames written so far are in {out / 'bar.pvd'}", file=sys.stderr)
        return EXIT_UNSTABLE
    if record["status"] == "interrupted":
        print(f"warpsph: interrupted at step {record['derived']['steps']}: checkpoint written; continue with "
              f"'warpsph resume {out}'", file=sys.stderr)
        return EXIT_INTERRUPTED
    return _report_done(record, out, quiet)


def _resume(args) -> int:
    from warpsph.scenarios.bar import CHECKPOINT_NAME, load_checkpoint, setup_from_record

    out = args.run_dir
    try:
        record = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        raise UsageError(f"DIR {str(out)!r} must hold a bar run (no readable run.json)")
    if record.get("status") == "completed":
        raise UsageError(f"DIR {str(out)!r} holds a completed run: nothing to resume")
    if not (out / CHECKPOINT_NAME).is_file():
        raise UsageError(f"DIR {str(out)!r} has no {CHECKPOINT_NAME} (run with --checkpoint-every STEPS)")
    setup = setup_from_record(record["parameters"])
    setup.validate()
    device = resolve_device(args.device or record["device"])
    restart = load_checkpoint(out)
    return _execute_bar(setup, out, device, args.quiet, int(record.get("checkpoint_every", 0)), restart)


def _run_bar(args) -> int:
    setup = _bar_setup(args)
    device = resolve_device(args.device)
    prepare_output_dir(args.out, args.overwrite)
    for warning in (setup.load_warning(), setup.grip_warning()):
        if warning:
            print(f"warpsph: note: {warning}", file=sys.stderr)
    return _execute_bar(setup, args.out, device, args.quiet, args.checkpoint_every)


def _report_done(record: dict, out: Path, quiet: bool) -> int:
    d = record["derived"]
    if not quiet:
        summary = record["damage"]
        damage = "no damage" if summary["peak_damage"] == 0.0 else (
            f"peak damage {summary['peak_damage']:.3f} at x = {summary['peak_x'] * 1e3:.2f} mm, "
            f"width (D > 0.5 peak) {summary['width_half_peak'] * 1e3:.2f} mm")
        print(f"done: {d['steps']} steps of {d['particles_total']} particles in {record['loop_wall_time_s']:.2f} s "
              f"({record['particle_steps_per_s']:.3g} particle-steps/s) on {record['device']}; {damage}; "
              f"output in {out}", file=sys.stderr)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "scenario" and getattr(args, "config", None) is not None:
            apply_config(parser.bar_parser, args.config)
            args = parser.parse_args(argv)  # flags on the command line override the file
        if args.command == "list":
            from warpsph.scenarios import SCENARIOS

            for name, description in SCENARIOS.items():
                print(f"{name:10s} {description}")
            return EXIT_OK
        if args.command == "plot":
            missing = [n for n in ("run.json", "profile.csv", "centre.csv") if not (args.run_dir / n).is_file()]
            if missing:
                raise UsageError(f"run_dir {str(args.run_dir)!r} must hold a finished bar run (no {missing[0]})")
            from warpsph.plotting import plot_bar_run

            try:
                print(plot_bar_run(args.run_dir, args.output or args.run_dir / "profiles.png"))
            except OSError as error:
                raise UsageError(f"--output cannot be written ({error.strerror or error})")
            return EXIT_OK
        if args.command == "study":
            from warpsph.study import STUDIES, run_study

            device = resolve_device(args.device)
            names = list(STUDIES) if args.name == "all" else [args.name]
            try:
                for name in names:
                    run_study(name, args.out, device, rerun=args.rerun, jobs=args.jobs,
                              log=lambda msg: print(msg, file=sys.stderr), size=args.size,
                              formulation=args.formulation)
            except RuntimeError as error:
                print(f"warpsph: error: {error}", file=sys.stderr)
                return EXIT_UNSTABLE
            return EXIT_OK
        if args.command == "bench":
            import warp as wp

            from warpsph.bench import BenchSettings, default_sizes, run_bench, write_bench
            from warpsph.neighbours import TABLE_SKIN

            device = resolve_device(args.device)
            sizes = args.particles_total or default_sizes(wp.get_device(device))
            document = run_bench(device, sizes, args.h_over_dx, args.steps, args.repeats,
                                 log=lambda msg: print(msg, flush=True),
                                 settings=BenchSettings(formulation=args.formulation, particle_order=args.particle_order,
                                                        neighbour_search=args.neighbour_search,
                                                        table_skin=TABLE_SKIN if args.table_skin is None
                                                        else args.table_skin,
                                                        cuda_graph=args.cuda_graph, max_registers=args.max_registers,
                                                        block_dim=args.block_dim,
                                                        keep_subnormals=args.keep_subnormals))
            if args.json:
                print(write_bench(document, args.json))
            return EXIT_OK
        if args.command == "report":
            if args.what == "benchmarks":
                from warpsph.bench import benchmark_markdown
                from warpsph.output import write_text

                output = args.output or Path("docs/benchmarks.md")
                write_text(output, benchmark_markdown(args.results))
                print(output)
                return EXIT_OK
            from warpsph.report import write_report

            try:
                print(write_report(args.studies, args.output or Path("docs/validation.md")))
            except FileNotFoundError as error:
                raise UsageError(str(error))
            return EXIT_OK
        if args.command == "resume":
            return _resume(args)
        if args.command == "scenario" and args.scenario == "bar":
            return _run_bar(args)
        if args.command == "scenario":
            raise UsageError("scenario must be one of: bar (see 'warpsph list')")
        parser.print_help()
        return EXIT_USAGE
    except ParameterError as error:
        print(f"warpsph: error: {FLAGS.get(error.name, error.name)} must be {error.allowed} (got {error.value!r})",
              file=sys.stderr)
        return EXIT_USAGE
    except UsageError as error:
        print(f"warpsph: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("warpsph: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
