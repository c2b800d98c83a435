"""warpsph plot DIR: PNG pictures of a bar run, a specimen run or a sweep."""

from __future__ import annotations

from warpsph.io.flags import EXIT_OK, UsageError
from warpsph.io.params import ParameterError


def run(args) -> int:
    if (args.run_dir / "sweep.csv").is_file():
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
