"""What the commands share: the Warp device, a run's output directory."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from warpsph.io.flags import UsageError

RUN_OUTPUTS = ("run.json", "energy.csv", "checkpoint.npz")
"""What every run directory holds, besides the series and the scenario's own outputs."""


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


