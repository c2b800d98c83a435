"""The argument parsers of every command: one-line errors, defaults shown."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from warpsph import __version__
from warpsph.io.flags import UsageError, add_arguments, number, options
from warpsph.io.params import FORMULATIONS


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
    sweep = commands.add_parser("sweep", help="a parameter sweep of any scenario on Dask distributed "
                                              "(warpsph.parallel.sweep)",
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
                       default=None, help="bar sizes (default: none with --specimen-voxels or --default-bar, else "
                       "24k and 195k on a CPU, 24k to 100M on a GPU)")
    bench.add_argument("--specimen-voxels", metavar="N", nargs="+", type=number("int", 0, integer=True),
                       default=None, help="edges of generated grain specimens of N^3 voxels of 1 um to time (the "
                       "COx-like claystone of 'scenario specimen --generate grains', rigid grains, pores and grips; "
                       "grains scaled down below 64 voxels; warpsph.studies.bench_specimen)")
    bench.add_argument("--default-bar", action="store_true",
                       help="also time the whole run of the default bar ('warpsph scenario bar', its frames and "
                       "records written): the loop's wall time over --repeats runs after one that compiles, where "
                       "a small run is bound by the host, not its kernels")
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
    report = commands.add_parser("report", help="regenerate docs/validation.md (from finished studies), "
                                 "docs/benchmarks.md (from bench JSON files) or docs/cli.md (from the parsers)",
                                 formatter_class=fmt)
    report.add_argument("what", nargs="?", choices=("validation", "benchmarks", "spheres", "cli"),
                        default="validation",
                        help="which report (spheres: the sphere studies' section of validation.md on its own, "
                        "docs/validation_spheres.md; cli: docs/cli.md, every command's flags)")
    report.add_argument("--studies", type=Path, default=Path("out/study"), help="studies' root directory")
    report.add_argument("--results", type=Path, default=Path("docs/results"), help="bench JSON directory")
    report.add_argument("--output", type=Path, default=None,
                        help="report to write (default: docs/validation.md, docs/benchmarks.md or docs/cli.md)")
    return parser

