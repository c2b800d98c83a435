"""Command line: ``warpsph scenario bar ...``, ``warpsph list``, ``warpsph --version``; one module
per command (run, plot, study, sweep, calibrate, bench), their parsers in :mod:`warpsph.cli.parser`.

Exit codes: 0 success, 2 bad input (one line naming the value and what is allowed, nothing
written), 3 the run went unstable (frames written so far stay valid, run.json says where).
"""

from __future__ import annotations

import sys

from warpsph.cli import bench, calibrate, plot, run, study, sweep
from warpsph.cli.parser import build_parser
from warpsph.io.flags import EXIT_USAGE, UsageError

COMMANDS = {"list": run.list_scenarios, "resume": run.resume, "plot": plot.run, "study": study.run,
            "report": study.report, "sweep": sweep.run, "calibrate": calibrate.run, "bench": bench.run}
"""Each command but ``scenario`` (whose parser is the scenario's own) and the function that runs it."""


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        args = parser.parse_args(argv)
        if args.command == "scenario" and args.scenario is not None:
            return run.run_scenario(parser.scenario_parsers[args.scenario], argv[argv.index(args.scenario) + 1:])
        if args.command in COMMANDS:
            return COMMANDS[args.command](args)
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
