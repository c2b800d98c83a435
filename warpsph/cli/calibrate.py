"""warpsph calibrate FILE.toml: fit damage parameters through the adjoint gradients."""

from __future__ import annotations

import sys
from pathlib import Path

from warpsph.io.flags import EXIT_OK, EXIT_UNSTABLE, UsageError
from warpsph.io.params import ParameterError


def run(args) -> int:
    """warpsph calibrate: everything checked before the directory is made (exit 2 with one line)."""
    from warpsph.calibration.calibrate import calibrate, load_calibration, prepare
    from warpsph.cli.common import init_warp_quietly
    from warpsph.core.solver import InstabilityError

    init_warp_quietly()  # no start-up banner, no line per module loaded, as a scenario run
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


