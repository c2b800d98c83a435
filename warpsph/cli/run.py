"""warpsph scenario NAME ..., warpsph resume DIR, warpsph list: one run of a scenario."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from warpsph.cli.common import prepare_output_dir, resolve_device
from warpsph.io.flags import EXIT_INTERRUPTED, EXIT_OK, EXIT_UNSTABLE, UsageError, build, config_defaults
from warpsph.io.params import ParameterError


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
        start = record.get("resumed_from_step", 0)
        steps = f"{d['steps'] - start} steps" + (f" (steps {start} to {d['steps']})" if start else "")
        print(f"done: {steps} of {d['particles_total']} particles in {record['loop_wall_time_s']:.2f} s "
              f"({record['particle_steps_per_s']:.3g} particle-steps/s) on {record['device']}"
              f"{'; ' + result if result else ''}; output in {out}", file=sys.stderr)
    for name, check in record.get("checks", {}).items():  # a result not to be trusted as it stands
        if not check["held"]:
            print(f"warpsph: warning: {check['failure']}: {check['what']} reached {check['value']:.3g}, over its "
                  f"limit {check['limit']:g} (run.json checks.{name}); {check['remedy']}", file=sys.stderr)
    return EXIT_OK


def resume(args) -> int:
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


def run_scenario(parser: argparse.ArgumentParser, argv: list[str]) -> int:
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



def list_scenarios(args) -> int:
    """warpsph list: every scenario and what it is."""
    from warpsph.core.scenario import available

    for name, scenario in available().items():
        print(f"{name:10s} {scenario.summary}")
    return EXIT_OK
