"""Run the README's first commands, one of each scenario kind, on this machine's CPU, and record
each one's wall time (with Warp's kernel cache filled, and for the bar also the first run on a
machine, which compiles the kernels), exit code and every warning or note it printed, into
docs/results/first_commands_cpu.json (the README quotes the times; tests/test_docs_numbers.py
checks them against this file):

    python tools/first_commands.py
"""
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "bar": "warpsph scenario bar --particles 151",
    "box": "warpsph scenario specimen --generate box --edge-voxels 16",
    "cavity": "warpsph scenario specimen --generate cavity --edge-voxels 20 --radius-voxels 2",
    "inclusion": "warpsph scenario specimen --generate inclusion --edge-voxels 20 --radius-voxels 2 "
                 "--inclusion-youngs-modulus 94.5e9 --inclusion-poisson-ratio 0.074 --inclusion-density 2650 "
                 "--strain-rate 3e3",
    "grains": "warpsph scenario specimen --generate grains --edge-voxels 16",
    "image": "warpsph scenario specimen --image docs/examples/rock16.npy --voxel-size 1e-6 "
             "--phases docs/examples/cox_phases.toml",
}
"""The README's commands, as a newcomer types them (each with --device cpu --out DIR added here)."""


def run(name: str, command: str, out: Path, env: dict | None = None) -> dict:
    words = command.split()
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "warpsph", *words[1:], "--device", "cpu", "--out", str(out / name)],
                          cwd=ROOT, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - started
    said = [line for line in (done.stdout + done.stderr).splitlines()
            if "warning" in line.lower() or line.startswith("warpsph: note")]
    return {"command": command, "exit_code": done.returncode, "wall_time_s": round(wall, 1), "warnings": said}


def cpu_model() -> str:
    """The processor's model name (Linux), else the machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        # the very first run on a machine compiles the kernels: the bar once with an empty cache
        cold = {**os.environ, "WARP_CACHE_PATH": str(Path(tmp) / "empty-kernel-cache")}
        results["bar_first_run"] = run("bar_first_run", COMMANDS["bar"], Path(tmp), env=cold)
        for name, command in COMMANDS.items():
            results[name] = run(name, command, Path(tmp))
            print(name, results[name]["wall_time_s"], "s", results[name]["exit_code"], results[name]["warnings"],
                  flush=True)
    document = {"commit": commit, "host_cpu": f"{cpu_model()}, {os.cpu_count()} cores",
                "device": "cpu", "commands": results}
    path = ROOT / "docs" / "results" / "first_commands_cpu.json"
    path.write_text(json.dumps(document, indent=1) + "\n")
    print(path)


if __name__ == "__main__":
    main()
