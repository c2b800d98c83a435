"""Where a run comes from: the source commit and the host it ran on, for run.json and benchmarks."""

from __future__ import annotations


def host_cpu() -> str:
    """The CPU model name (Linux /proc/cpuinfo), else what the platform module knows."""
    import platform

    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def source_commit() -> str | None:
    """The git commit of the warpsph source tree this run uses, if it runs from a checkout
    (with '+dirty' for uncommitted changes); None for an installed copy. WARPSPH_SOURCE_COMMIT,
    when set, names it instead: a copy of a working tree sent to another machine can carry a
    stale .git of its own, so the job that sends it says which commit it is."""
    import os
    import subprocess
    from pathlib import Path

    if os.environ.get("WARPSPH_SOURCE_COMMIT"):
        return os.environ["WARPSPH_SOURCE_COMMIT"]
    root = Path(__file__).resolve().parents[2]  # the checkout: warpsph/io/ is two folders down
    if not (root / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return (sha + ("+dirty" if dirty else "")) if sha else None
