"""`warpsph bench`: the cost of one full time step of the bar pipeline, per phase.

A bar of the paper's 201 x 11 x 11 shape is refined by a factor s in every direction to reach a
requested particle count (24 321 s^3 particles), with the support radius held at R dx. After a
warm-up (which also compiles or loads every kernel), ``steps`` steps are timed with the device
synchronised at both ends, ``repeats`` times; the median is reported. Per-phase times come from a
separate instrumented pass (CUDA events, or the CPU's wall clock, whose launches are
synchronous). Output, guards and energy sampling are not part of the timed step. A generated
grain specimen is timed the same way (``--specimen-voxels``, warpsph.studies.bench_specimen): its entries
go to the document's ``specimens``, the bars' stay in ``rows``.
"""

from __future__ import annotations

import json
import time as wallclock
from contextlib import nullcontext
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import warp as wp

from warpsph.io.markdown import table as _table
from warpsph.core.neighbours import TABLE_SKIN
from warpsph.core.model import Model
from warpsph.io.params import Numerics
from warpsph.io.provenance import host_cpu
from warpsph.scenarios.bar import BarParameters, build_problem
from warpsph.core.solver import Solver, fast_math_modules, load_kernels, set_fast_math

PAPER_PARTICLES = 201 * 11 * 11

# Work of one step, counted from the kernels (floors in docs/benchmarks.md). Bytes: every
# per-particle array each pass reads and writes, once (neighbours' reads served by cache), plus
# the hash-grid build's key/index arrays; an estimate of the traffic that must reach memory.
BYTES_PER_PARTICLE_STEP = {"neighbours": 40, "kinematics": 180, "damage": 260, "momentum": 208, "integration": 112}
# Flops: per neighbour inside the support (kinematics ~100, damage ~22, momentum ~150 with the
# viscosity and hourglass terms), per grid candidate tested and rejected (~10 per pass, 3
# passes; the 27 cells of a query hold about 27/(4 pi/3) = 6.4 times the neighbours), and per
# particle (two 3x3 inverses, the eigenvalues, the stress, the integration).
FLOPS_PER_NEIGHBOUR = 272
FLOPS_PER_CANDIDATE = 30
CANDIDATES_PER_NEIGHBOUR = 27.0 / (4.0 * 3.14159265 / 3.0)
FLOPS_PER_PARTICLE = 300
TABLE_ACCESSES = 3  # the neighbour table, read by the three passes (written only at a fill, rare with a skin)
PHASES = ("neighbours", "kinematics", "damage", "momentum", "integration")


def bar_for(particles_total: int, support_over_dx: float, formulation: str = "ulsph") -> BarParameters:
    """The paper's densest bar refined to about particles_total particles, support = R dx."""
    scale = (particles_total / PAPER_PARTICLES) ** (1.0 / 3.0)
    n = max(21, int(round(201 * scale)))
    layers = max(3, int(round(11 * scale)))
    dx = 0.2 / n
    return BarParameters(particles=n, layers=layers, frames=1,
                    numerics=Numerics(smoothing_length=support_over_dx * dx, kernel_support="h",
                                      formulation=formulation))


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


def step_work(particles: int, neighbours: float, table: bool = True) -> tuple[float, float]:
    """(bytes, flops) one step must at least move and compute, by the counts above. With a
    neighbour table the grid's candidates are tested once, not in each pass (an upper bound: a
    skinned table is filled far less often), and its entries are read by the three passes (4 B
    each time)."""
    per_particle = sum(BYTES_PER_PARTICLE_STEP.values()) + (TABLE_ACCESSES * 4 * neighbours if table else 0)
    candidate_flops = FLOPS_PER_CANDIDATE / 3 if table else FLOPS_PER_CANDIDATE
    flops = particles * (FLOPS_PER_PARTICLE + neighbours * (FLOPS_PER_NEIGHBOUR
                                                            + candidate_flops * CANDIDATES_PER_NEIGHBOUR))
    return float(particles * per_particle), float(flops)


def device_limits(device: str) -> dict:
    """Measured copy bandwidth [B/s] (device-to-device array copy, read + write counted) and
    sustained float32 rate [flop/s] (independent multiply-add chains, the scalar code Warp
    generates; a CPU's SIMD peak is higher, but Warp's CPU kernels run one thread, unvectorised)."""
    import warpsph.kernels.diagnostics as diagnostics

    dev = wp.get_device(device)
    n = (1 << 28) if dev.is_cuda else (1 << 25)  # 1 GiB on a GPU, 128 MiB on a CPU
    src = wp.zeros(n, dtype=wp.float32, device=dev)
    dst = wp.zeros(n, dtype=wp.float32, device=dev)
    wp.copy(dst, src)
    wp.synchronize_device(dev)
    start = wallclock.perf_counter()
    repeats = 10 if dev.is_cuda else 3
    for _ in range(repeats):
        wp.copy(dst, src)
    wp.synchronize_device(dev)
    bandwidth = 2 * 4 * n * repeats / (wallclock.perf_counter() - start)
    threads = (1 << 22) if dev.is_cuda else (1 << 14)
    iterations = 4096 if dev.is_cuda else 2048
    out = wp.zeros(threads, dtype=wp.float32, device=dev)
    wp.launch(diagnostics.fp32_throughput, dim=threads, inputs=[iterations, 1.0], outputs=[out], device=dev)
    wp.synchronize_device(dev)
    start = wallclock.perf_counter()
    wp.launch(diagnostics.fp32_throughput, dim=threads, inputs=[iterations, 1.0], outputs=[out], device=dev)
    wp.synchronize_device(dev)
    rate = 16.0 * threads * iterations / (wallclock.perf_counter() - start)
    return {"copy_bandwidth_bytes_per_s": bandwidth, "fp32_flops_per_s": rate}


def _device_bytes_in_use(device) -> int | None:
    """Bytes the device's memory pool holds for live allocations, or None (no pool: a CPU)."""
    if device.is_cuda and wp.is_mempool_enabled(device):
        return int(wp.get_mempool_used_mem_current(device))
    return None


def _kernel_resources(solver: Solver, device) -> dict | None:
    """Registers and local memory per thread of each neighbour-pass kernel as compiled (CUDA)."""
    if not device.is_cuda:
        return None
    return {name: wp.get_cuda_kernel_properties(kernel, device, block_dim=solver.block_dim)
            for name, kernel in solver.kernels.items()}


def _timed_steps(solver: Solver, state, spare, dt: float, steps: int, graph):
    """Advance ``steps`` steps (an even number when a graph of two steps replays them)."""
    if graph is not None:
        for _ in range(steps // 2):
            wp.capture_launch(graph)
        return state, spare
    for _ in range(steps):
        solver.step(state, spare, dt)
        state, spare = spare, state
    return state, spare


@dataclass(frozen=True)
class BenchSettings:
    """How the timed step runs; the defaults are the solver's own settings."""

    formulation: str = "ulsph"
    """"ulsph" or "tlsph"."""
    particle_order: str = "cell"
    """"cell" (the solver's numbering) or "lattice" (to measure what ordering buys)."""
    neighbour_search: str = "table"
    """"table" (the solver's: a neighbour table) or "grid" (every pass walks the hash grid)."""
    table_skin: float = TABLE_SKIN
    """The table's skin over the support radius (0: refilled whenever a particle moved)."""
    cuda_graph: bool = False
    """Replay the step as a captured CUDA graph of two steps (no per-launch host cost)."""
    max_registers: int | None = None
    """CUDA register cap of the neighbour-pass kernels (None: the compiler's choice)."""
    block_dim: int | None = None
    """CUDA threads per block of the neighbour passes (None: Warp's 256)."""
    keep_subnormals: bool = False
    """Leave the CPU's subnormal arithmetic on (kernels/fpenv.py; it is only switched on, never
    off, so use a fresh process)."""
    fast_math: tuple[str, ...] | None = None
    """The neighbour-pass modules built with CUDA fast math, the others with IEEE maths, for the
    rest of the process (warpsph.core.solver.set_fast_math); None: the kernels' own settings."""

    def on(self, device) -> "BenchSettings":
        """These settings as they apply on device: the CUDA ones dropped on a CPU."""
        if device.is_cuda:
            return self
        return replace(self, cuda_graph=False, max_registers=None, block_dim=None, fast_math=None)

    def record(self, device) -> dict:
        """The settings as the JSON records them."""
        applied = self.on(device)
        record = asdict(applied)
        del record["keep_subnormals"]
        record["subnormals_flushed"] = device.is_cpu and not applied.keep_subnormals
        # what the CUDA build took, the kernels' own settings included (a CPU build has no fast math)
        record["fast_math"] = fast_math_modules() if device.is_cuda else []
        return record


def bench_case(particles_total: int, support_over_dx: float, device: str, steps: int, repeats: int,
               warmup: int = 4, settings: BenchSettings = BenchSettings()) -> dict:
    """Time one bar size on one device; returns one row of the results."""
    dev = wp.get_device(device)
    settings = settings.on(dev)
    setup = bar_for(particles_total, support_over_dx, settings.formulation)
    setup.validate()
    row = bench_problem(build_problem(setup, settings.particle_order), setup.time_step_cfl, dev, steps, repeats,
                        warmup, settings)
    return {"particles": row["particles"],
            "bar": f"{setup.particles} x {setup.resolved_layers} x {setup.resolved_layers}",
            "support_over_dx": support_over_dx, **row}


def bench_problem(problem, dt: float, device, steps: int, repeats: int, warmup: int, settings: BenchSettings) -> dict:
    """Time the full step (Solver.step, as the run loop takes it) of one problem on a device:
    ``warmup`` steps, ``repeats`` timed runs of ``steps`` steps (the median is reported), then one
    instrumented run for the phases; returns what every row of the results has."""
    dev = wp.get_device(device)
    settings = settings.on(dev)
    load_kernels(dev)
    wp.synchronize_device(dev)
    in_use_before = _device_bytes_in_use(dev)
    model = Model.from_problem(problem, dev)
    solver = Solver(model, settings.max_registers, flush_subnormals=not settings.keep_subnormals,
                    block_dim=settings.block_dim, neighbour_table=settings.neighbour_search == "table",
                    table_skin=settings.table_skin)
    state, spare = model.state(), model.state()
    solver.initialise(state)
    for _ in range(warmup):
        solver.step(state, spare, dt)
        state, spare = spare, state
    wp.synchronize_device(dev)
    in_use_after = _device_bytes_in_use(dev)
    neighbours = float(solver.fields.neighbour_count.numpy().mean())

    graph = None
    if settings.cuda_graph:
        with wp.ScopedCapture(device=dev) as capture:
            solver.step(state, spare, dt)
            solver.step(spare, state, dt)
        graph = capture.graph
        steps += steps % 2
    times = []
    for _ in range(repeats):
        wp.synchronize_device(dev)
        start = wallclock.perf_counter()
        state, spare = _timed_steps(solver, state, spare, dt, steps, graph)
        wp.synchronize_device(dev)
        times.append((wallclock.perf_counter() - start) / steps)
    per_step = float(np.median(times))

    clock = _PhaseClock(dev)
    solver.phase = clock
    state, spare = _timed_steps(solver, state, spare, dt, steps, None)
    phases = {name: t / steps for name, t in clock.collect().items()}
    solver.phase = lambda name: nullcontext()

    n = model.particle_count
    table_arrays = (solver.search.neighbours.table, solver.search.neighbours.count)
    bytes_ours = _array_bytes(model, state, spare, solver.fields) + sum(a.size * 4 for a in table_arrays)
    table = solver.search.capacity > 0
    work_bytes, work_flops = step_work(n, neighbours, table)
    memory = (in_use_after - in_use_before) if in_use_before is not None else bytes_ours
    return {
        "particles": n,
        **settings.record(dev),
        "neighbour_table_capacity": solver.search.capacity,
        "neighbour_table_fills": solver.search.fills,  # the first included
        "steps_run": warmup + steps * (repeats + 1),
        "kernel_resources": _kernel_resources(solver, dev),
        "neighbours_per_particle": neighbours,
        "time_per_step_s": per_step,
        "time_per_step_repeats_s": times,
        "phase_time_per_step_s": phases,
        "particle_steps_per_s": n / per_step,
        "neighbour_pairs_per_s": n * neighbours / per_step,
        "device_memory_bytes": int(memory),
        "device_memory_per_particle_bytes": memory / n,
        "array_bytes_per_particle": bytes_ours / n,
        "step_bytes": work_bytes,
        "step_flops": work_flops,
    }


def _log_cells(row: dict) -> str:
    """The columns of a log line every row has: neighbours, time, rates, memory, phases."""
    share = row["phase_time_per_step_s"]
    return (f"{row['neighbours_per_particle']:>6.1f} {row['time_per_step_s'] * 1e3:>9.3f} "
            f"{row['particle_steps_per_s']:>10.3g} {row['neighbour_pairs_per_s']:>10.3g} "
            f"{row['device_memory_per_particle_bytes']:>10.0f}  " + " ".join(f"{share[p] * 1e3:>7.3f}" for p in PHASES))


LOG_HEADER = (f"{'nbrs':>6} {'ms/step':>9} {'p-steps/s':>10} {'pairs/s':>10} {'B/particle':>10}  "
              + " ".join(f"{p[:6]:>7}" for p in PHASES))


def run_bench(device: str, particles_totals: list[int], ratios: list[float], steps: int, repeats: int,
              log=print, settings: BenchSettings = BenchSettings(), specimen_voxels: list[int] = (),
              time_specimen=None) -> dict:
    """Every (size, ratio) pair of bars, then every specimen edge, on one device; returns the JSON
    document. time_specimen(edge, device, steps, repeats, settings=...) times one specimen
    (warpsph.studies.bench_specimen.bench_specimen, passed in by the caller: that module builds on this one)."""
    dev = wp.get_device(device)
    if settings.on(dev).fast_math is not None:
        set_fast_math(settings.fast_math)
    load_kernels(dev)
    limits = device_limits(device)
    log(f"{dev.name}: copy bandwidth {limits['copy_bandwidth_bytes_per_s'] / 1e9:.1f} GB/s, "
        f"float32 {limits['fp32_flops_per_s'] / 1e9:.1f} GFLOP/s (measured)")
    rows = []
    if particles_totals:
        log(f"{'particles':>11} {'bar':>17} {'R':>5} " + LOG_HEADER)
    for total in particles_totals:
        for ratio in ratios:
            row = bench_case(total, ratio, device, steps, repeats, settings=settings)
            rows.append(row)
            log(f"{row['particles']:>11} {row['bar']:>17} {ratio:>5.3g} " + _log_cells(row))
    specimens = []
    if specimen_voxels:
        log(f"{'specimen':>11} {'particles':>11} {'bodies':>6} " + LOG_HEADER)
    for edge in specimen_voxels:
        row = time_specimen(edge, device, steps, repeats, settings=settings)
        specimens.append(row)
        log(f"{row['specimen']:>11} {row['particles']:>11} {row['bodies']:>6} " + _log_cells(row))
    return {
        "device": str(dev),
        "device_name": dev.name,
        "host_cpu": host_cpu(),
        "warp_version": wp.config.version,
        "steps": steps,
        "repeats": repeats,
        **settings.record(dev),
        "limits": limits,
        "phases": list(PHASES),
        "rows": rows,
        "specimens": specimens,
    }


def write_bench(document: dict, path: Path) -> Path:
    from warpsph.io.output import write_json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, document)
    return path


def default_sizes(device) -> list[int]:
    """From the paper's 24k particles up: to 1.6M on a CPU, to 100M on a GPU with the memory."""
    if not device.is_cuda:
        return [PAPER_PARTICLES, 8 * PAPER_PARTICLES]  # 24k and 195k
    sizes = [PAPER_PARTICLES, 8 * PAPER_PARTICLES, 64 * PAPER_PARTICLES, 343 * PAPER_PARTICLES]
    if device.total_memory > 60e9:
        sizes.append(4096 * PAPER_PARTICLES)  # 99.6M
    return sizes



def _memory_cell(doc: dict, row: dict) -> str:
    """B/particle for the table: files from before the pool measure (no particle_order) took a
    free-memory delta on CUDA, which the pool's caching makes meaningless."""
    if doc["device"] != "cpu" and "particle_order" not in row:
        return "n/a"
    return f"{row['device_memory_per_particle_bytes']:.0f}"


def _search_label(doc: dict) -> str:
    """How a file's passes found their neighbours (files from before the table walked the grid)."""
    if doc.get("neighbour_search") != "table":
        return "grid walk"
    return f"neighbour table, skin {doc['table_skin']:g} of the support" if "table_skin" in doc else "neighbour table, no skin"


def _floors(row: dict, limits: dict) -> tuple[float, float]:
    """(memory floor, compute floor) of one row [s per step], by today's work counts (older files
    stored their own, from the same counts but with the table read four times)."""
    work_bytes, work_flops = step_work(row["particles"], row["neighbours_per_particle"],
                                       row.get("neighbour_search") == "table")
    return work_bytes / limits["copy_bandwidth_bytes_per_s"], work_flops / limits["fp32_flops_per_s"]


STEP_COLUMNS = ("neighbours", "ms/step", "particle-steps/s", "pairs/s", "B/particle")


def _step_cells(doc: dict, row: dict) -> list[str]:
    """The cells every row has, after its own: STEP_COLUMNS, then each phase's time."""
    return [f"{row['neighbours_per_particle']:.1f}", f"{row['time_per_step_s'] * 1e3:.3f}",
            f"{row['particle_steps_per_s']:.3g}", f"{row['neighbour_pairs_per_s']:.3g}", _memory_cell(doc, row),
            *(f"{row['phase_time_per_step_s'][p] * 1e3:.3f}" for p in doc["phases"])]


def _bar_table(doc: dict, limits: dict | None) -> list[str]:
    """The bars of one file, with the floors where the file measured the device's limits."""
    header = ["particles", "bar", "R", *STEP_COLUMNS, *(f"{p} [ms]" for p in doc["phases"])]
    if limits:
        header += ["memory floor [ms]", "compute floor [ms]", "binding floor", "x above it"]
    rows = []
    for row in doc["rows"]:
        cells = [f"{row['particles']:,}", row["bar"], f"{row['support_over_dx']:g}", *_step_cells(doc, row)]
        if limits and "step_bytes" in row:
            memory, compute = _floors(row, limits)
            binding = max(memory, compute)
            cells += [f"{memory * 1e3:.3f}", f"{compute * 1e3:.3f}", "memory" if memory > compute else "compute",
                      f"{row['time_per_step_s'] / binding:.1f}"]
        elif limits:
            cells += ["", "", "", ""]
        rows.append(cells)
    return _table(header, rows)


def benchmark_markdown(results: Path) -> str:
    """docs/benchmarks.md from every bench_*.json under results (one per device and run)."""
    results = Path(results)
    lines = ["# warpsph benchmarks", "",
             "Generated by `warpsph report benchmarks` from the JSON files in `docs/results/`, each written by "
             "`warpsph bench --json` (the full step: the neighbour search, the kinematics, damage and momentum "
             "passes and "
             "the integration; no output; after a warm-up, device-synchronised, median of repeats). Bars are the "
             "paper's 201 x 11 x 11 refined evenly; R is the support radius over the particle spacing. B/particle: the "
             "device memory pool's live bytes per particle on a GPU (n/a in files from before that measure), the "
             "arrays' bytes on the CPU. Each file's heading names its formulation, particle order, neighbour "
             "search and any CUDA graph, register cap or block size. Floors: the "
             f"bytes a step must move ({sum(BYTES_PER_PARTICLE_STEP.values())} B per particle: every per-particle "
             f"array each pass reads and writes, once; with a neighbour table also {4 * TABLE_ACCESSES} B per "
             "neighbour, its entries read by the three passes) over the measured copy bandwidth, and the step's "
             f"float32 work ({FLOPS_PER_NEIGHBOUR} flops per neighbour, {FLOPS_PER_CANDIDATE} per rejected grid "
             "candidate (a third of that with a table, whose fill alone walks the grid), "
             f"{FLOPS_PER_PARTICLE} per particle, counted from the kernels) over the measured float32 rate. "
             "Specimens (`--specimen-voxels`, warpsph.studies.bench_specimen) are the generated COx-like claystone "
             "of N^3 "
             "voxels: their step also moves the rigid grains (counted in integration) and gives their particles the "
             "matrix's stress (in damage); the floors count the bars' kernels only and are not given for them. The "
             "default bar run (`--default-bar`) is the whole of `warpsph scenario bar` with its frames and records, "
             "its loop's wall time (median of runs after one that compiles): what a small run costs, host "
             "included. The analysis comes first; the tables of every result file follow it.", ""]
    notes = results.parent / "benchmarks_notes.md"  # the analysis first, then every file's table
    if notes.is_file():
        lines += [notes.read_text().strip(), ""]
    from warpsph.studies.report_decomposition import decomposition_markdown

    lines += decomposition_markdown(results)
    if notes.is_file():
        lines += ["# Every result file", ""]
    for path in sorted(results.glob("bench_*.json")):
        doc = json.loads(path.read_text())
        limits = doc.get("limits")
        setting = [doc.get("formulation", "ulsph"), f"{doc.get('particle_order', 'lattice')} order",
                   _search_label(doc)]
        if doc.get("cuda_graph"):
            setting.append("CUDA graph")
        if doc["device"] == "cpu" and not doc.get("subnormals_flushed"):
            setting.append("subnormals kept")
        if doc.get("block_dim"):
            setting.append(f"{doc['block_dim']} threads per block")
        if doc.get("max_registers"):
            setting.append(f"register cap {doc['max_registers']}")
        lines += [f"## `{path.name}`: {doc['device_name']} ({doc['device']}), host {doc['host_cpu']}, "
                  f"Warp {doc['warp_version']}, {', '.join(setting)}", ""]
        entries = doc["rows"] + doc.get("specimens", [])
        resources = entries[0].get("kernel_resources") if entries else None
        if resources:
            lines += ["Registers (local memory) per thread: " + ", ".join(
                f"{name} {r['register_count']} ({r['local_memory_size']} "
                "B)" for name, r in resources.items()) + ".", ""]
        if limits:
            lines += [f"Measured: copy bandwidth {limits['copy_bandwidth_bytes_per_s'] / 1e9:.1f} GB/s, float32 "
                      f"{limits['fp32_flops_per_s'] / 1e9:.1f} GFLOP/s.", ""]
        if doc["rows"]:
            lines += _bar_table(doc, limits) + [""]
        if doc.get("default_bar"):
            bar = doc["default_bar"]
            lines += _table(["default bar run", "particles", "steps", "frames", "loop wall time [s]", "ms/step"],
                            [["`warpsph scenario bar`", f"{bar['particles']:,}", f"{bar['steps']}", f"{bar['frames']}",
                              f"{bar['median_loop_wall_time_s']:.3f} (median of {len(bar['loop_wall_time_s'])})",
                              f"{bar['time_per_step_s'] * 1e3:.3f}"]]) + [""]
        if doc.get("specimens"):
            header = ["specimen", "particles", "bodies", *STEP_COLUMNS, *(f"{p} [ms]" for p in doc["phases"])]
            lines += _table(header, [[row["specimen"], f"{row['particles']:,}", f"{row['bodies']}", *_step_cells(doc, row)]
                                     for row in doc["specimens"]]) + [""]
    return "\n".join(lines) + "\n"
