"""warpsph sweep FILE.toml: a parameter sweep of any scenario on Dask distributed."""

from __future__ import annotations

import sys
from pathlib import Path

from warpsph.io.flags import EXIT_OK, EXIT_UNSTABLE, UsageError
from warpsph.io.params import ParameterError


def run(args) -> int:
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
