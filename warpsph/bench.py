"""`warpsph bench`: the cost of one full time step of the bar pipeline, per phase.

A bar of the paper's 201 x 11 x 11 shape is refined by a factor s in every direction to reach a
requested particle count (24 321 s^3 particles), with the support radius held at R dx. After a
warm-up (which also compiles or loads every kernel), ``steps`` steps are timed with the device
synchronised at both ends, ``repeats`` times; the median is reported. Per-phase times come from a
separate instrumented pass (CUDA events, or the CPU's wall clock, whose launches are
synchronous). Output, guards and energy sampling are not part of the timed step.
"""

from __future__ import annotations

import time as wallclock
from pathlib import Path

import numpy as np
import warp as wp

from warpsph.params import BarSetup, Numerics
from warpsph.runner import host_cpu
from warpsph.scenarios.bar import build_geometry, build_model
from warpsph.solver import Solver, load_kernels

PAPER_PARTICLES = 201 * 11 * 11
PHASES = ("neighbours", "kinematics", "damage", "momentum", "integration")


def bar_for(particles_total: int, support_over_dx: float) -> BarSetup:
    """The paper's densest bar refined to about particles_total particles, support = R dx."""
    scale = (particles_total / PAPER_PARTICLES) ** (1.0 / 3.0)
    n = max(21, int(round(201 * scale)))
    layers = max(3, int(round(11 * scale)))
    dx = 0.2 / n
    return BarSetup(particles=n, layers=layers, frames=1,
                    numerics=Numerics(smoothing_length=support_over_dx * dx, kernel_support="h"))


class _PhaseClock:
    """Accumulates per-phase device time: CUDA events on a GPU, wall clock on the CPU."""

    def __init__(self, device):
        self.device = device
        self.cuda = device.is_cuda
        self.pending: list[tuple[str, object, object]] = []
        self.totals = {p: 0.0 for p in PHASES}

    def __call__(self, name):
        clock = self

        class _Scope:
            def __enter__(self):
                if clock.cuda:
                    self.start = wp.Event(device=clock.device, enable_timing=True)
                    wp.record_event(self.start)
                else:
                    self.start = wallclock.perf_counter()

            def __exit__(self, *exc):
                if clock.cuda:
                    end = wp.Event(device=clock.device, enable_timing=True)
                    wp.record_event(end)
                    clock.pending.append((name, self.start, end))
                else:
                    clock.totals[name] += wallclock.perf_counter() - self.start

        return _Scope()

    def collect(self) -> dict[str, float]:
        wp.synchronize_device(self.device)
        for name, start, end in self.pending:
            self.totals[name] += wp.get_event_elapsed_time(start, end) * 1e-3
        self.pending.clear()
        return self.totals


def _array_bytes(*holders) -> int:
    total = 0
    for holder in holders:
        for value in vars(holder).values():
            if isinstance(value, wp.array):
                total += value.capacity
    return total


def bench_case(particles_total: int, support_over_dx: float, device: str, steps: int, repeats: int,
               warmup: int = 3) -> dict:
    """Time one bar size on one device; returns one row of the results."""
    setup = bar_for(particles_total, support_over_dx)
    setup.validate()
    dev = wp.get_device(device)
    load_kernels(dev)
    free_before = dev.free_memory if dev.is_cuda else None
    geometry = build_geometry(setup)
    model = build_model(setup, geometry, dev)
    solver = Solver(model)
    state, spare = model.state(), model.state()
    solver.initialise(state)
    dt = setup.time_step_cfl
    for _ in range(warmup):
        solver.step(state, spare, dt)
        state, spare = spare, state
    wp.synchronize_device(dev)
    free_after = dev.free_memory if dev.is_cuda else None
    neighbours = float(solver.fields.neighbour_count.numpy().mean())

    times = []
    for _ in range(repeats):
        wp.synchronize_device(dev)
        start = wallclock.perf_counter()
        for _ in range(steps):
            solver.step(state, spare, dt)
            state, spare = spare, state
        wp.synchronize_device(dev)
        times.append((wallclock.perf_counter() - start) / steps)
    per_step = float(np.median(times))

    clock = _PhaseClock(dev)
    solver.phase = clock
    for _ in range(steps):
        solver.step(state, spare, dt)
        state, spare = spare, state
    phases = {name: t / steps for name, t in clock.collect().items()}
    solver.phase = lambda name: __import__("contextlib").nullcontext()

    n = model.particle_count
    bytes_ours = _array_bytes(model, state, spare, solver.fields)
    memory = (free_before - free_after) if dev.is_cuda else bytes_ours
    return {
        "particles": n,
        "bar": f"{setup.particles} x {setup.resolved_layers} x {setup.resolved_layers}",
        "support_over_dx": support_over_dx,
        "neighbours_per_particle": neighbours,
        "time_per_step_s": per_step,
        "time_per_step_repeats_s": times,
        "phase_time_per_step_s": phases,
        "particle_steps_per_s": n / per_step,
        "neighbour_pairs_per_s": n * neighbours / per_step,
        "device_memory_bytes": int(memory),
        "device_memory_per_particle_bytes": memory / n,
        "array_bytes_per_particle": bytes_ours / n,
    }


def run_bench(device: str, particles_totals: list[int], ratios: list[float], steps: int, repeats: int,
              log=print) -> dict:
    """Every (size, ratio) pair on one device; returns the JSON document."""
    dev = wp.get_device(device)
    rows = []
    log(f"{'particles':>11} {'bar':>17} {'R':>5} {'nbrs':>6} {'ms/step':>9} {'p-steps/s':>10} "
        f"{'pairs/s':>10} {'B/particle':>10}  " + " ".join(f"{p[:6]:>7}" for p in PHASES))
    for total in particles_totals:
        for ratio in ratios:
            row = bench_case(total, ratio, device, steps, repeats)
            rows.append(row)
            share = row["phase_time_per_step_s"]
            log(f"{row['particles']:>11} {row['bar']:>17} {ratio:>5.3g} {row['neighbours_per_particle']:>6.1f} "
                f"{row['time_per_step_s'] * 1e3:>9.3f} {row['particle_steps_per_s']:>10.3g} "
                f"{row['neighbour_pairs_per_s']:>10.3g} {row['device_memory_per_particle_bytes']:>10.0f}  "
                + " ".join(f"{share[p] * 1e3:>7.3f}" for p in PHASES))
    return {
        "device": str(dev),
        "device_name": dev.name,
        "host_cpu": host_cpu(),
        "warp_version": wp.config.version,
        "steps": steps,
        "repeats": repeats,
        "phases": list(PHASES),
        "rows": rows,
    }


def write_bench(document: dict, path: Path) -> Path:
    from warpsph.output import write_json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, document)
    return path


def default_sizes(device) -> list[int]:
    """From the paper's 24k particles up: to 1.6M on a CPU, to 100M on a GPU with the memory."""
    if not device.is_cuda:
        return [PAPER_PARTICLES, 8 * PAPER_PARTICLES]
    sizes = [PAPER_PARTICLES, 8 * PAPER_PARTICLES, 64 * PAPER_PARTICLES, 343 * PAPER_PARTICLES]
    if device.total_memory > 60e9:
        sizes.append(4096 * PAPER_PARTICLES)  # 99.6M
    return sizes

