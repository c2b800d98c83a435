"""warpsph study NAME and warpsph report: the studies, their runs and the reports."""

from __future__ import annotations

import sys
from pathlib import Path

from warpsph.cli.common import resolve_device
from warpsph.io.flags import EXIT_OK, EXIT_UNSTABLE, UsageError


def run(args) -> int:
    """warpsph study NAME."""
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


def report(args) -> int:
    """warpsph report [validation|benchmarks|spheres]."""
    if args.what == "cli":
        from warpsph.cli.reference import cli_markdown
        from warpsph.io.output import write_text

        output = args.output or Path("docs/cli.md")
        write_text(output, cli_markdown())
        print(output)
        return EXIT_OK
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
