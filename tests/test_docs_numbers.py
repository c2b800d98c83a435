"""The README's numbers against the committed files they cite, so that they cannot drift.

Every number in the README's opening (everything before "## Running") must be matched by a claim
below or by an exemption that says why it is not a result (an equation number, a definition).
Each claim is a regular expression that must match the README exactly once, whose groups must
equal the strings computed from the files it names, rounded as the README quotes them; the
README block (paragraph or list item) holding the match must name each of those files, and the
commit in a file's name. So a README number that is edited, a number added to the opening
without a claim, or a result file that changes, each fails here. The commands of the README's
bash blocks must also parse, and no two runs may write to the same output directory.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from warpsph.core.analysis import PAPER_PEAK_DAMAGE, WIDTH_FRACTION, WIDTH_THRESHOLD

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
GUIDE = ROOT / "docs" / "guide.md"
"""The user guide, where the README's long form went: the numbers below are quoted there."""


# --- formatting: how the README writes numbers ------------------------------------------------

def sci(value: float, digits: int) -> str:
    """1.66e8 style: `digits` significant digits, no '+' and no leading zeros in the exponent."""
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def fixed(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}"


def grouped(value: int) -> str:
    """12 231 style: thousands separated by a space."""
    return f"{int(value):,}".replace(",", " ")


def ratio(slow: float, fast: float) -> str:
    return fixed(slow / fast, 2)


# --- sources ----------------------------------------------------------------------------------

def load(path: str):
    full = ROOT / path
    if path.endswith(".json"):
        return json.loads(full.read_text())
    if path.endswith(".csv"):
        data = np.genfromtxt(full, delimiter=",", names=True)
        return {name: np.asarray(data[name], dtype=np.float64) for name in data.dtype.names}
    return full.read_text()


def row(bench: dict, **match) -> dict:
    """The one row of a bench JSON whose fields equal `match` (floats to 1e-9)."""
    found = [r for r in bench["rows"] if all(np.isclose(r[k], v, rtol=1e-9) if isinstance(v, float) else r[k] == v
                                             for k, v in match.items())]
    assert len(found) == 1, (match, [(r["particles"], r["support_over_dx"]) for r in bench["rows"]])
    return found[0]


def md_row(text: str, first_cell: str) -> list[str]:
    """The cells of the markdown table row whose first cell is `first_cell`."""
    rows = [line for line in text.splitlines() if line.startswith(f"| {first_cell} |")]
    assert len(rows) == 1, first_cell
    return [cell.strip() for cell in rows[0].strip().strip("|").split("|")]


def md_column(text: str, first_cell: str, heading: str) -> str:
    """The cell under `heading` in the row `first_cell`, from the table that holds that row."""
    lines = text.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_cell} |"))
    while not lines[k - 1].startswith("| ---"):
        k -= 1
    header = [cell.strip() for cell in lines[k - 2].strip().strip("|").split("|")]
    return md_row(text, first_cell)[header.index(heading)]


def section(text: str, heading: str) -> str:
    """The markdown section that starts with `heading`, up to the next heading of its level."""
    level = heading.split()[0]
    start = text.index(heading)
    end = text.find(f"\n{level} ", start + len(heading))
    return text[start:] if end < 0 else text[start:end]


def number_after(text: str, pattern: str) -> float:
    """The number captured by `pattern` (one group), which must occur once in `text`."""
    found = re.findall(pattern, text)
    assert len(found) == 1, (pattern, found)
    return float(found[0])


R = "docs/results/"
CPU_RUN = R + "bar151_cpu_3450b6f_run.json"
CPU_PROFILE = R + "bar151_cpu_3450b6f_profile.csv"
GPU_RUN = R + "bar151_h100_20d01c1_run.json"
# the default run's cost on the CPU after issue 15's pair-loop diet, and before it in the same session
CPU_RUN_NOW = R + "issue15/bar151_cpu_732b55a_run.json"
CPU_RUN_BEFORE_DIET = R + "issue15/bar151_cpu_3d8b293_run.json"
VALIDATION = "docs/validation.md"


def crossing(run: dict) -> float:
    """The time of the centre's D = 0.28 over L/c."""
    return run["damage"]["centre_time_to_0.28"] / (0.5 * run["parameters"]["length"] / run["derived"]["wave_speed"])


def damage_beyond(profile: dict) -> tuple[str, str]:
    """(largest D beyond the last damaged station, that station's |x| in mm)."""
    x, d = profile["x"], profile["damage"]
    edge = np.abs(x[d > 0]).max()
    return f"{d[np.abs(x) > edge].max():g}", fixed(edge * 1e3, 1)


def rebound(profile: dict, record: dict) -> tuple[str, ...]:
    """The unloaded zone's bounds [mm], mean and most compressive stress over sigma0 (analysis.py)."""
    from warpsph.core.analysis import BarRun, exact_solution_errors

    run = BarRun(profile=profile, centre={}, energy={}, parameters=record["parameters"], derived=record["derived"])
    errors = exact_solution_errors(run)
    low, high = errors["inner_region"]
    return (fixed(low * 1e3, 1), fixed(high * 1e3, 1), fixed(errors["inner_stress_mean"], 3),
            fixed(-errors["inner_stress_error"], 2))


def front_overshoot(profile: dict) -> tuple[str, str]:
    """The largest strain where D = 0 at the end time, and where [mm]."""
    undamaged = profile["damage"] == 0.0
    k = int(np.argmax(profile["strain_xx"][undamaged]))
    return fixed(profile["strain_xx"][undamaged][k], 4), fixed(profile["x"][undamaged][k] * 1e3, 0)


def bad_input_rows(text: str) -> str:
    rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| ---")]
    return str(len(rows) - 1)  # less the header row


@dataclass
class Claim:
    pattern: str
    """Regular expression on the README (whitespace in it matches any run of spaces and newlines)."""
    files: tuple[str, ...]
    """Files the groups are computed from, in the order `expect` takes them."""
    expect: Callable[..., tuple]
    """The groups' strings, from the loaded files."""
    also: tuple[tuple[str, ...], ...] = ()
    """Other file sets that must give the same strings (the README says they agree)."""
    cite: bool = True
    """The README block must name each file (False for the bar's definition: Table 1's inputs,
    checked against the default run's record)."""

    def regex(self) -> re.Pattern:
        """The pattern with each run of spaces outside a character class matching any whitespace
        (the README wraps its lines)."""
        return re.compile(re.sub(r"\[[^\]]*\]| +", lambda m: m.group() if m.group()[0] == "[" else r"\s+",
                                 self.pattern))


def _frames(run):
    return str(len(run["frames"]))


CLAIMS = [
    # --- the opening paragraph: docs/validation.md's mesh study -------------------------------
    Claim(r"Version (0\.1) reproduces", ("pyproject.toml",),
          lambda p: (".".join(re.search(r'version = "([^"]+)"', p).group(1).split(".")[:2]),), cite=False),
    Claim(r"\(its mesh study, run on the (CPU), committed in ([0-9a-f]{7})\)", (VALIDATION,),
          lambda v: ("CPU" if "Run on cpu" in section(v, "## Mesh study") else "?", "3f7d33c")),
    Claim(r"the three bars' widths where D > (0\.5) of the peak lie within ([\d.]+)% of their mean", (VALIDATION,),
          lambda v: (f"{WIDTH_FRACTION:g}", md_column(section(v, "## Mesh study"), "fixed h, support 2h | end time",
                                                       "D > 0.5 peak").rstrip("%"))),
    Claim(r"is ([\d.]+) mm wide against ([\d.]+) and ([\d.]+) mm", (VALIDATION,),
          lambda v: tuple(md_column(section(v, "## Mesh study"), f"N{n}_support-h", "width D > 0.5 peak [mm]")
                          for n in (101, 151, 201))),
    # --- what the bar shows: the bar's definition, as the default run recorded it -------------
    Claim(r"A bar (\d+) mm long \(x from (-\d+) mm to (\+\d+) mm\)", (CPU_RUN,),
          lambda r: (f"{r['parameters']['length'] * 1e3:g}", f"{-r['parameters']['length'] * 5e2:g}",
                     f"+{r['parameters']['length'] * 5e2:g}"), cite=False),
    Claim(r"\(L = (\d+) mm, c = sqrt\(E0/rho\) = ([\d.]+) m/s\)", (CPU_RUN,),
          lambda r: (f"{r['parameters']['length'] * 5e2:g}", fixed(r["derived"]["wave_speed"], 1)), cite=False),
    Claim(r"damage\s+threshold eps_t0 = ([\d.]+),", (CPU_RUN,),
          lambda r: (f"{r['parameters']['material']['initial_failure_strain']:g}",), cite=False),
    # --- the default run ----------------------------------------------------------------------
    Claim(r"`warpsph scenario bar`: N = (\d+), (\d+) x (\d+) layers, ([\d ]+) particles, (\d+) steps to "
          r"t = ([\d.]+) L/c = ([\d.]+) us, (\d+) VTU frames \(", (CPU_RUN,),
          lambda r: (str(r["parameters"]["particles"]), str(r["parameters"]["layers"]), str(r["parameters"]["layers"]),
                     grouped(r["derived"]["particles_total"]), str(r["derived"]["steps"]),
                     f"{r['parameters']['end_time'] / (0.5 * r['parameters']['length'] / r['derived']['wave_speed']):.2g}",
                     fixed(r["parameters"]["end_time"] * 1e6, 1), _frames(r)), also=((GPU_RUN,),)),
    Claim(r"\*\*CPU\*\*, this project's (\d+)-core Intel Xeon", (CPU_RUN_NOW,),
          lambda r: (str(r["host_cores"]) if r["device"] == "cpu" and "Xeon" in r["host_cpu"] else "?",)),
    Claim(r"`issue15/bar151_cpu_732b55a_run.json`: ([\d.]+) s for the time loop with its frames, ([\d.e]+)\s+"
          r"particle-steps/s", (CPU_RUN_NOW,),
          lambda r: (fixed(r["loop_wall_time_s"], 1), sci(r["particle_steps_per_s"], 2))),
    Claim(r"pair-loop diet of `docs/benchmarks.md`, at ([\d.e]+) \(`issue15/bar151_cpu_3d8b293_run.json`\)",
          (CPU_RUN_BEFORE_DIET,), lambda r: (sci(r["particle_steps_per_s"], 2),)),
    Claim(r"the (\d+) x (\d+) x (\d+) bar at the default run's support/dx = ([\d.]+),\s+commit 3450b6f, "
          r"`bench_cpu_3450b6f_ratio.json`\): ([\d.e]+)", (R + "bench_cpu_3450b6f_ratio.json", CPU_RUN_NOW),
          lambda b, r: (*row(b, support_over_dx=r["derived"]["support_over_spacing"])["bar"].split(" x "),
                        fixed(r["derived"]["support_over_spacing"], 2),
                        sci(row(b, support_over_dx=r["derived"]["support_over_spacing"])["particle_steps_per_s"], 2))
          if b["device"] == "cpu" else ("?",)),
    Claim(r"\*\*GPU\*\*, an (NVIDIA H100 80GB HBM3), commit 20d01c1, `bar151_h100_20d01c1_run.json`: ([\d.]+) s for\s+"
          r"the time loop \(([\d.]+) s in all\), most of it writing the frames: ([\d.e]+) particle-steps/s", (GPU_RUN,),
          lambda r: (r["device_name"], fixed(r["loop_wall_time_s"], 1), fixed(r["total_wall_time_s"], 1),
                     sci(r["particle_steps_per_s"], 2))),
    Claim(r"the (H100 80GB HBM3), commit 3450b6f\): ([\d.]+) ms per\s+step for a bar of ([\d ]+) particles "
          r"\((\d+) x (\d+) x (\d+), support ([\d.]+) dx\) and ([\d.e]+)\s+particle-steps/s at ([\d.]+)M particles "
          r"\(`bench_h100_3450b6f.json`\)", (R + "bench_h100_3450b6f.json",),
          lambda b: (b["device_name"].removeprefix("NVIDIA "), fixed(b["rows"][0]["time_per_step_s"] * 1e3, 3),
                     grouped(b["rows"][0]["particles"]), *b["rows"][0]["bar"].split(" x "),
                     f"{b['rows'][0]['support_over_dx']:g}", sci(row(b, particles=8342103)["particle_steps_per_s"], 3),
                     fixed(row(b, particles=8342103)["particles"] / 1e6, 2))),
    Claim(r"([\d.e]+) at ([\d.]+)M particles,\s+which fit on the (\d+) GB card in ([\d.]+) GB, (\d+) B per particle "
          r"\(`bench_h100_3450b6f_100M.json`\)", (R + "bench_h100_3450b6f_100M.json",),
          lambda b: (sci(b["rows"][0]["particle_steps_per_s"], 3), fixed(b["rows"][0]["particles"] / 1e6, 1),
                     re.search(r"(\d+)GB", b["device_name"]).group(1), fixed(b["rows"][0]["device_memory_bytes"] / 1e9, 1),
                     fixed(b["rows"][0]["device_memory_per_particle_bytes"], 0))),
    # --- its damage: the CPU run, and the H100's the same -------------------------------------
    Claim(r"peak\s+damage ([\d.]+) at the centre, a damaged zone ([\d.]+) mm wide where D > ([\d.]+) of the peak "
          r"\(([\d.]+) mm where\s+D > ([\de.-]+)\)", (CPU_RUN,),
          lambda r: (fixed(r["damage"]["peak_damage"], 1), fixed(r["damage"]["width_half_peak"] * 1e3, 1),
                     f"{WIDTH_FRACTION:g}",
                     fixed(r["damage"]["width_above_1e-3"] * 1e3, 1),
                     sci(WIDTH_THRESHOLD, 1)), also=((GPU_RUN,),)),
    Claim(r"and D = (\d+) at every station beyond \|x\| = ([\d.]+) mm", (CPU_PROFILE,), damage_beyond,
          also=((R + "bar151_h100_20d01c1_profile.csv",),)),
    Claim(r"passes the paper's\s+([\d.]+) at t = ([\d.]+) us = ([\d.]+) L/c", (CPU_RUN,),
          lambda r: (f"{PAPER_PEAK_DAMAGE:g}",
                     fixed(r["damage"]["centre_time_to_0.28"] * 1e6, 1), fixed(crossing(r), 2)), also=((GPU_RUN,),)),
    # --- Choices: the particle numbering, the neighbour table, flush-to-zero --------------------
    Claim(r"time: ([\d.]+)x at ([\d.]+)M particles on an NVIDIA (H200) \(commit 09fea2f",
          (R + "bench_h200_09fea2f_lattice.json", R + "bench_h200_09fea2f_cell.json"),
          lambda lat, cell: (ratio(row(lat, particles=8342103)["time_per_step_s"], row(cell, particles=8342103)["time_per_step_s"]),
                             fixed(8342103 / 1e6, 1), cell["device_name"].removeprefix("NVIDIA "))),
    Claim(r"\), ([\d.]+)x and ([\d.]+)x at (\d+)k particles and support ([\d.]+) and\s+([\d.]+) dx on the CPU "
          r"\(committed in eaa0b33", (R + "bench_cpu_lattice_order.json", R + "bench_cpu_cell_order.json"),
          lambda lat, cell: (*(ratio(a["time_per_step_s"], b["time_per_step_s"]) for a, b in zip(lat["rows"], cell["rows"])),
                             str(round(cell["rows"][0]["particles"] / 1e3)), fixed(cell["rows"][0]["support_over_dx"], 2),
                             f"{cell['rows'][1]['support_over_dx']:g}")
          if cell["device"] == "cpu" else ("?",)),
    Claim(r"a skin of (\d+)% of it \(Verlet's device\)", (R + "bench_h100_3450b6f.json",),
          lambda b: (f"{b['table_skin'] * 100:g}",)),
    Claim(r"\((\d+) fills in the (\d+) steps of the bench's ([\d.]+)M bar, `bench_h100_3450b6f.json`:",
          (R + "bench_h100_3450b6f.json",),
          lambda b: (str(row(b, particles=8342103)["neighbour_table_fills"]), str(row(b, particles=8342103)["steps_run"]),
                     fixed(8342103 / 1e6, 2))),
    Claim(r"\(4 B per entry: (\d+) entries,\s+(\d+) B per particle at support ([\d.]+) dx in that file\)",
          (R + "bench_h100_3450b6f.json",),
          lambda b: (str(row(b, particles=8342103)["neighbour_table_capacity"]),
                     str(4 * row(b, particles=8342103)["neighbour_table_capacity"]),
                     f"{row(b, particles=8342103)['support_over_dx']:g}")),
    Claim(r"the step ([\d.]+)x faster at (\d+)k and ([\d.]+)x at ([\d.]+)M particles on an H100 \(commit 3dba1d4,",
          (R + "bench_h100_3dba1d4_grid.json", R + "bench_h100_3dba1d4.json"),
          lambda g, t: (fixed(g["rows"][0]["time_per_step_s"] / row(t, particles=24321)["time_per_step_s"], 1),
                        str(round(g["rows"][0]["particles"] / 1e3)),
                        fixed(row(g, particles=8342103)["time_per_step_s"] / row(t, particles=8342103)["time_per_step_s"], 1),
                        fixed(8342103 / 1e6, 2)) if "H100" in t["device_name"] else ("?",)),
    Claim(r"and ([\d.]+)x at (\d+)k, support ([\d.]+)\s+and ([\d.]+) dx, on the CPU \(committed in 740375c",
          (R + "bench_cpu_3dba1d4_grid.json", R + "bench_cpu_3dba1d4.json"),
          lambda g, t: (*{fixed(a["time_per_step_s"] / b["time_per_step_s"], 1) for a, b in zip(g["rows"], t["rows"])},
                        str(round(t["rows"][0]["particles"] / 1e3)), fixed(t["rows"][0]["support_over_dx"], 2),
                        f"{t['rows'][1]['support_over_dx']:g}")),
    Claim(r"the CPU step ([\d.]+)x faster at (\d+)k and ([\d.]+)x at (\d+)k particles \(committed in\s+22da2ce",
          (R + "bench_cpu_subnormals_kept.json", R + "bench_cpu.json"),
          lambda kept, flushed: (ratio(kept["rows"][0]["time_per_step_s"], flushed["rows"][0]["time_per_step_s"]),
                                 str(round(flushed["rows"][0]["particles"] / 1e3)),
                                 ratio(kept["rows"][1]["time_per_step_s"], flushed["rows"][1]["time_per_step_s"]),
                                 str(round(flushed["rows"][1]["particles"] / 1e3)))
          if not kept["subnormals_flushed"] and flushed["subnormals_flushed"] else ("?",)),
    # --- numbers measured by tests: the test's own record ---------------------------------------
    Claim(r"keeps its momentum\s+to ([\de.-]+) of the momentum its particles exchange with the variational form "
          r"\(ULSPH and TLSPH\),\s+and drifts by ([\de.-]+) with the symmetric and ([\de.-]+) with the difference form",
          ("tests/test_conservation.py",),
          lambda t: (sci(number_after(t, r"drift ([\d.e-]+) \(ulsph\)"), 1),
                     sci(number_after(t, r"([\d.e-]+) for the symmetric form"), 2),
                     sci(number_after(t, r"drift = ([\d.e-]+) of the momentum exchanged"), 2))),
    Claim(r"\(measured up to ([\de.-]+) of\s+the stress scale on a damaged bar:", ("tests/test_bar_verification.py",),
          lambda t: (sci(number_after(t, r"another order through the softening branch: measured up to ([\d.e-]+)"), 1),)),
    Claim(r"\((\d+\.\d)-(\d+\.\d) mm from the centre,\s+the region `warpsph/core/analysis.py` compares with the exact "
          r"solution's zero\) is (-\d\.\d+) sigma0 on\s+average and (-\d\.\d+) sigma0 at its most",
          (CPU_PROFILE, CPU_RUN), lambda profile, record: rebound(profile, record)),
    Claim(r"the strain where D = 0 reaches ([\d.]+) at the end time, at the unloading front \(x = (-?\d+) mm\), "
          r"against eps_t0 = 0\.022", (CPU_PROFILE,), front_overshoot),
    Claim(r"at N = 201 have by far the most neighbours per particle \(support ([\d.]+) dx, `docs/validation.md`\)",
          (VALIDATION,), lambda v: (md_column(section(v, "## Mesh study"), "N201_support-2h", "support/dx"),)),
    Claim(r"`docs/bad_inputs.md` lists (\d+) kinds", ("docs/bad_inputs.md",), lambda t: (bad_input_rows(t),)),
    Claim(r"the CPU's flush-to-zero; (\d+) kinds of bad input", ("docs/bad_inputs.md",),
          lambda t: (bad_input_rows(t),), cite=False),
]

EXEMPT = [
    (r"eqs\. 9-12", "equation numbers of the paper"),
    (r"eq\. \(4\)", "an equation number"),
    (r"eq\. \(8c?\)", "equation numbers of the paper"),
    (r"support of 2h", "the name of a support convention"),
    (r"about 10 mm square", "the layer rule's target (flag table: the odd count nearest 10 mm / dx)"),
]


def readme() -> str:
    """The text whose numbers the claims check: the user guide (the README keeps none of them)."""
    return GUIDE.read_text(encoding="utf-8")


def blocks(text: str) -> list[tuple[int, int]]:
    """(start, end) of each paragraph or list item."""
    cuts = sorted({0, len(text)} | {m.end() for m in re.finditer(r"\n\s*\n", text)}
                  | {m.start() + 1 for m in re.finditer(r"\n\s*- ", text)})
    return list(zip(cuts[:-1], cuts[1:]))


def block_of(text: str, position: int) -> str:
    return next(text[a:b] for a, b in blocks(text) if a <= position < b)


@pytest.mark.parametrize("claim", CLAIMS, ids=[re.sub(r"\W+", "_", re.sub(r"\\[sd]|\[[^\]]*\]", "", c.pattern))
                                               .strip("_")[:40] for c in CLAIMS])
def test_readme_number_matches_its_source(claim):
    text = readme()
    matches = list(claim.regex().finditer(text))
    assert len(matches) == 1, f"README must quote this exactly once: {claim.pattern!r} ({len(matches)} found)"
    quoted = tuple(" ".join(g.split()) for g in matches[0].groups())
    for files in (claim.files,) + claim.also:
        expected = tuple(str(e) for e in claim.expect(*(load(f) for f in files)))
        assert quoted == expected, f"README quotes {quoted}, {', '.join(files)} give {expected}"
    if claim.cite:
        block = block_of(text, matches[0].start())
        for f in claim.files:
            name = Path(f).name
            assert name in block, f"the README block quoting {quoted} must name {name}"
            commit = re.search(r"_([0-9a-f]{7})[_.]", name)
            if commit:
                assert commit.group(1) in block.replace(name, ""), f"... and its commit {commit.group(1)}"


def test_every_number_in_the_opening_is_checked():
    text = readme()
    opening_end = text.index("\n## Running")
    covered = np.zeros(len(text), dtype=bool)
    for claim in CLAIMS:
        for m in claim.regex().finditer(text):
            for g in range(1, (m.lastindex or 0) + 1):
                covered[m.start(g):m.end(g)] = True
    for pattern, _why in EXEMPT:
        for m in re.finditer(pattern, text):
            covered[m.start():m.end()] = True
    masked = re.sub(r"`[^`]*`", lambda m: " " * len(m.group()), text[:opening_end])  # file names, commands
    masked = re.sub(r"\]\([^)]*\)", lambda m: " " * len(m.group()), masked)  # link targets
    masked = re.sub(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7}\b", lambda m: " " * 7, masked)  # commits
    loose = [(m.group(), text[max(0, m.start() - 30):m.end() + 10].replace("\n", " "))
             for m in re.finditer(r"(?<![\w.])[-+]?\d[\d.]*(?:e[-+]?\d+)?", masked)
             if not covered[m.start():m.end()].all()]
    assert not loose, f"numbers in the README's opening without a claim in this test: {loose}"


def test_commits_of_unnamed_files():
    """'committed in <hash>' next to a result file whose name carries no commit: the hash is in
    that file's git history (skipped without git)."""
    text = readme()
    try:
        subprocess.run(["git", "-C", str(ROOT), "rev-parse"], check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("no git checkout")
    found = list(re.finditer(r"committed\s+in\s+([0-9a-f]{7})", text))
    assert found
    cited = r"`(?:docs/(?:results/)?)?([\w.-]+\.(?:json|md|csv))`"
    for m in found:
        commit = m.group(1)
        after = text[m.end():text.index(")", m.end())]
        start = next(a for a, b in blocks(text) if a <= m.start() < b)
        names = re.findall(cited, after) or re.findall(cited, text[start:m.start()])[-1:]
        assert names, f"committed in {commit}: which file?"
        for name in names:
            path = next(p for p in (f"docs/results/{name}", f"docs/{name}", name) if (ROOT / p).exists())
            log = subprocess.run(["git", "-C", str(ROOT), "log", "--format=%h", "--abbrev=7", "--", path],
                                 check=True, capture_output=True, text=True).stdout.split()
            if not log:
                pytest.skip(f"{path} has no history here (a shallow or exported tree)")
            assert commit in log, f"{path} was never committed in {commit} (its history: {log})"


# --- the README's commands ----------------------------------------------------------------------

def readme_commands() -> list[list[str]]:
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(encoding="utf-8") + readme(), re.S):
        for line in block.splitlines():
            line = re.split(r"\s{2,}#", line)[0].strip()
            for part in filter(None, (p.strip() for p in line.split("&&"))):
                words = shlex.split(part)
                if words[0] == "warpsph":
                    commands.append(words[1:])
    return commands


def test_readme_commands_parse_and_each_run_has_its_own_directory():
    from warpsph.cli import build_parser

    parser = build_parser()
    outs = []
    for words in readme_commands():
        if "--help" in words:
            with pytest.raises(SystemExit) as stop:
                parser.parse_args(words)
            assert stop.value.code == 0, words
            continue
        args = parser.parse_args(words)
        if words[0] == "scenario":
            assert not args.overwrite, words
            assert args.out not in outs, f"{shlex.join(words)} writes into {args.out}, which an earlier command filled"
            outs.append(args.out)
        if words[0] == "plot":
            assert args.run_dir in outs, f"plot {args.run_dir}: no earlier command of the README runs there"
    assert len(outs) >= 3



# --- the README's first commands and the suite's duration ------------------------------------

def test_the_readme_quotes_its_first_commands_as_measured():
    """Each row of the README's table of first commands is a command of
    docs/results/first_commands_cpu.json with its wall time as measured there (rounded to the
    second), every one of them exited 0 and printed no warning, and the README names the commit;
    the bar's first run, which compiles the kernels, and the suite's duration likewise."""
    text = README.read_text(encoding="utf-8")
    doc = load("docs/results/first_commands_cpu.json")
    rows = re.findall(r"^\| [^|]+ \| `(warpsph [^`]+)` \| (\d+) s \|$", text, re.M)
    measured = {c["command"]: c for name, c in doc["commands"].items() if name != "bar_first_run"}
    assert {command for command, _ in rows} == set(measured)
    for command, seconds in rows:
        entry = measured[command]
        assert seconds == f"{entry['wall_time_s']:.0f}" and entry["exit_code"] == 0 and not entry["warnings"], entry
    assert f"commit {doc['commit']}" in text
    first = doc["commands"]["bar_first_run"]["wall_time_s"]
    assert re.search(rf"\({first:.0f} s for the bar there\)", text)
    suite = load("docs/results/test_suite_cpu.json")
    assert f"took {suite['wall_time_s'] / 60:.0f} minutes" in text and f"commit {suite['commit']}" in text
