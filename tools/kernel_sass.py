"""Static SASS counts of ONE pair-loop iteration of the neighbour passes momentum.compute_acceleration,
momentum.compute_acceleration_collocated, kinematics.compute_deformation and damage.update_damage_and_stress
for sm_90 (H100, H200), from cubins that Warp's NVRTC builds here from the current source, into a fresh
temporary directory (no GPU needed), disassembled by nvdisasm.

    python tools/kernel_sass.py [--fast-math MODULE ...] [--no-fast-math MODULE ...] [--json PATH] [--listing]

(MODULE: momentum, kinematics, damage; the A/B of Warp's fast_math module option over the source's own
setting. The header and the JSON give the setting each module was compiled with.)

Per kernel: registers per thread (EIATTR_REGCOUNT, parsed as tools/kernel_registers.py does, which
compiles when imported), total instructions (its .text section with the slow-path subroutines, no NOP
padding), and in one loop iteration: instructions, LDG global loads by width (32-bit or narrower, .64,
.128; how many .CONSTANT), FCHK and CALL (IEEE division/sqrt checks, slow-path calls), MUFU by op.

The loop. The modules are also compiled with line info (--generate-line-info; the tool stops unless
the instruction streams match the plain build's), and ``nvdisasm -c -gi`` tags each instruction with
its outermost source line. The anchor is the LDG tagged with the kernel's line
``j = neighbours.table[k, i]``. The SASS is cut into basic blocks at labels and after BRA/EXIT/RET
(CALL falls through, callees are not followed), edges come from branch targets, dominators give the
back edges, and the pair loop is the smallest natural loop (a head and the blocks that reach one of
its back edges without passing it) holding the anchor. These kernels have three loops (and the
BRA-to-self after the last EXIT): Warp's grid-stride loop around the kernel (holds the anchor but is
larger), the pair loop, and the hash grid's cell walk inside it (does not hold the anchor). The pair loop's head tests ``from_table`` and
the loop holds both walks, so the table path is every loop block on a path head -> anchor -> back
edge: blocks reachable from the head (not re-entering it) that reach the anchor, and all blocks
reachable from the anchor. The rest, the hash-grid fallback (``wp.hash_grid_query`` set up lazily,
``wp.hash_grid_query_next`` and its cell walk), is left out and counted in ``grid excluded``.

Limits: static counts, not dynamic. Each block counts once, so branches in the body count in full,
both sides of an if/else (distance and rigid-body tests, the viscosity and hourglass ifs and the two
hourglass mismatch forms, the multi-material rows, the slow-path CALL sequences): an upper bound on
one pair's instructions, slow-path subroutine bodies aside; an inner loop would count one trip.
Hoisted loop-invariant code is outside the loop. No latency, occupancy or traffic. ``--listing``
prints each loop's SASS with its source lines.
"""
import argparse
import collections
import glob
import inspect
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

import warp as wp

import warpsph.kernels.damage as damage
import warpsph.kernels.kinematics as kinematics
import warpsph.kernels.momentum as momentum

MODULES = {"momentum": momentum, "kinematics": kinematics, "damage": damage}
KERNELS = [(momentum, "compute_acceleration"), (momentum, "compute_acceleration_separated"),
           (momentum, "compute_acceleration_collocated"),
           (kinematics, "compute_deformation"), (damage, "update_damage_and_stress")]
TABLE_READ = re.compile(r"neighbours\.table\[k, i\]")

from kernel_registers import register_counts  # noqa: E402  (tools/ is the script's directory)


def nvdisasm() -> str:
    """$NVDISASM, nvdisasm on the PATH, or the one of the pip package nvidia-cuda-nvdisasm."""
    wheel = glob.glob(os.path.join(sys.prefix, "lib", "python*", "site-packages", "nvidia", "*", "bin", "nvdisasm"))
    return os.environ.get("NVDISASM") or shutil.which("nvdisasm") or (wheel and wheel[0]) or sys.exit("no nvdisasm")


INSTRUCTION = re.compile(r"^\s+/\*([0-9a-f]{4,})\*/\s+(@!?U?P\w+\s+)?([A-Z][\w.]*)\s*(.*?)\s*;")
LINE_INFO = re.compile(r'//## File "([^"]+)", line (\d+)(?: inlined at "([^"]+)", line (\d+))?')


def disassemble(cubin: str) -> dict[str, list[dict]]:
    """{kernel symbol: [{addr, guard, op, args, src: (file, line), labels}]} of one cubin."""
    text = subprocess.run([nvdisasm(), "-c", "-gi", cubin], check=True, capture_output=True, text=True).stdout
    kernels, current, src, labels = {}, None, None, []
    for line in text.splitlines():
        if m := re.match(r"\s*\.section\s+\.text\.(\w+),", line):
            current = kernels.setdefault(m.group(1), [])
        elif m := LINE_INFO.search(line):  # the last of a group (no "inlined at") is the outermost
            src = (m.group(3), int(m.group(4))) if m.group(3) else (m.group(1), int(m.group(2)))
        elif m := re.match(r"^(\S+):\s*$", line):
            labels.append(m.group(1))
        elif (m := INSTRUCTION.match(line)) and current is not None:
            current.append(dict(addr=int(m.group(1), 16), guard=(m.group(2) or "").strip(), op=m.group(3),
                                args=m.group(4), src=src, labels=labels))
            labels = []
    return kernels


def blocks_of(code: list[dict]):
    """Basic blocks (lists of instruction indices) and their successor sets."""
    ends = ("BRA", "BRX", "JMP", "JMX", "EXIT", "RET")
    starts = {0} | {n for n, ins in enumerate(code) if ins["labels"]}
    starts = sorted(starts | {n + 1 for n, ins in enumerate(code) if ins["op"].split(".")[0] in ends} - {len(code)})
    blocks = [list(range(a, b)) for a, b in zip(starts, starts[1:] + [len(code)])]
    block_at = {label: b for b, block in enumerate(blocks) for label in code[block[0]]["labels"]}
    successors = []
    for b, block in enumerate(blocks):
        last = code[block[-1]]
        base = last["op"].split(".")[0]  # a predicate operand (BRA !P0, `(...)) or BRA.DIV is conditional
        unconditional = last["guard"] in ("", "@PT") and not re.match(r"!?U?P(\d|T\b)", last["args"]) \
            and not re.search(r"\.(DIV|CONV)\b", last["op"])
        out = set()
        if base == "BRA" and (m := re.search(r"`\((\S+?)\)", last["args"])):
            out.add(block_at[m.group(1)])
        elif base in ("BRX", "JMP", "JMX"):
            sys.exit(f"indirect branch at {last['addr']:#x}: not handled")
        if not (unconditional and base in ("BRA", "EXIT", "RET")) and b + 1 < len(blocks):
            out.add(b + 1)
        successors.append(out)
    return blocks, successors


def reach(start: int, successors, allowed: set, stop=()) -> set:
    """Blocks of `allowed` reachable from `start`, following no edge into `stop`."""
    seen, todo = set(), [start]
    while todo:
        b = todo.pop()
        if b not in seen and b in allowed:
            seen.add(b)
            todo += [s for s in successors[b] if s not in stop]
    return seen


def pair_loop(code: list[dict], anchor: int):
    """(table-path blocks, the loop's other blocks, blocks) of the smallest natural loop holding `anchor`."""
    blocks, successors = blocks_of(code)
    live = reach(0, successors, set(range(len(blocks))))
    predecessors = collections.defaultdict(set)
    for b in live:
        for s in successors[b]:
            predecessors[s].add(b)
    dominators, changed = {b: set(live) for b in live} | {0: {0}}, True
    while changed:
        changed = False
        for b in sorted(live - {0}):
            new = {b} | set.intersection(*(dominators[p] for p in predecessors[b]))
            changed, dominators[b] = changed or new != dominators[b], new
    loops = collections.defaultdict(set)  # head: the natural loop of all its back edges
    for tail in live:
        for head in successors[tail] & dominators[tail]:
            loops[head].add(head)
            todo = [tail]
            while todo:
                if (b := todo.pop()) not in loops[head]:
                    loops[head].add(b)
                    todo += predecessors[b]
    at = next(b for b, block in enumerate(blocks) if anchor in block)
    holding = [(len(body), head, body) for head, body in loops.items() if at in body]
    if not holding:
        sys.exit("the table read is in no loop")
    _, head, body = min(holding)
    before = {b for b in reach(head, successors, body, {head}) if at in reach(b, successors, body, {head})}
    path = before | reach(at, successors, body, {head})
    return path, body - path, blocks


def tally(instructions: list[dict]) -> dict:
    loads = collections.Counter(i["op"] for i in instructions if i["op"].startswith("LDG"))
    mufu = collections.Counter(i["op"][5:] for i in instructions if i["op"].startswith("MUFU."))
    width = collections.Counter({"32": 0, "64": 0, "128": 0})  # "32": 32-bit or narrower (.U8, .S16, ...)
    for op, n in loads.items():
        width["128" if ".128" in op else "64" if ".64" in op else "32"] += n
    return dict(instructions=len(instructions), ldg=sum(loads.values()), **{f"ldg_{w}": n for w, n in width.items()},
                ldg_constant=sum(n for op, n in loads.items() if ".CONSTANT" in op),
                ldg_by_op=dict(sorted(loads.items())),
                fchk=sum(i["op"].startswith("FCHK") for i in instructions),
                call=sum(i["op"].startswith("CALL") for i in instructions), mufu=dict(sorted(mufu.items())))


def source_state() -> str:
    """The commit the kernels were compiled at, and whether their folder had uncommitted edits."""
    folder = os.path.dirname(os.path.abspath(momentum.__file__))
    git = lambda *a: subprocess.run(["git", "-C", folder, *a], capture_output=True, text=True).stdout.strip()  # noqa
    return (git("rev-parse", "--short", "HEAD") or "?") + (" + uncommitted edits" if git("status", "-s", ".") else "")


def compile_all(out: str, lineinfo: bool) -> dict[str, str]:
    """{module name: cubin path} of the kernels' modules, compiled for sm_90 into `out`."""
    cubins = {}
    for name in dict.fromkeys(module.__name__ for module, _ in KERNELS):
        wp.set_module_options({"lineinfo": lineinfo}, module=sys.modules[name])
        paths = wp.compile_aot_module(sys.modules[name], arch=90, use_ptx=False,
                                      module_dir=os.path.join(out, "lineinfo" if lineinfo else "plain"))
        cubins[name] = next(str(p) for p in paths if str(p).endswith(".cubin"))
    return cubins


def measure(listing: bool) -> dict[str, dict]:
    out = tempfile.mkdtemp(prefix="warpsph-sass-")  # fresh: the counts are of the source as it is now
    plain, tagged = compile_all(out, lineinfo=False), compile_all(out, lineinfo=True)
    results = {}
    for module, kernel in KERNELS:
        if not hasattr(module, kernel):  # an older tree (PYTHONPATH=bench_trees/NAME) may lack it
            continue
        # a kernel of a factory (kernels.momentum.variational_kernels) shares its key with its
        # siblings: the mangled name, key and hash, tells them apart
        mangled = getattr(module, kernel).get_mangled_name()
        symbol_re, streams = re.compile(rf"{re.escape(mangled)}_cuda_kernel_forward"), []
        for cubin in (plain[module.__name__], tagged[module.__name__]):
            symbol, code = next((s, c) for s, c in disassemble(cubin).items() if symbol_re.fullmatch(s))
            streams.append([(i["guard"], i["op"], re.sub(r"_[0-9a-f]{8}_", "_", i["args"])) for i in code])
        if streams[0] != streams[1]:
            sys.exit(f"{kernel}: line info changed the SASS; the counts would not be those of the plain build")
        func = getattr(module, kernel).func  # from here on, `code` is the line-tagged build's
        lines, first = inspect.getsourcelines(func)
        table_line = first + next(n for n, text in enumerate(lines) if TABLE_READ.search(text))
        source = inspect.getsourcefile(func)
        anchors = [n for n, i in enumerate(code) if i["op"].startswith("LDG") and i["src"] and i["src"][1] == table_line
                   and os.path.realpath(i["src"][0]) == os.path.realpath(source)]
        if not anchors:
            sys.exit(f"{kernel}: no LDG tagged with {source}:{table_line}")
        path, excluded, blocks = pair_loop(code, anchors[0])
        body = [code[n] for b in sorted(path) for n in blocks[b]]
        results[f"{module.__name__.rsplit('.', 1)[1]}.{kernel}"] = dict(
            registers=register_counts(tagged[module.__name__])[symbol],
            total_instructions=sum(i["op"] != "NOP" for i in code), grid_excluded=sum(len(blocks[b]) for b in excluded),
            loop=dict(first=hex(body[0]["addr"]), last=hex(body[-1]["addr"]), blocks=len(path), table_line=table_line),
            **tally(body))
        if listing:
            print(f"\n## {kernel}: {len(body)} instructions on the table path (anchor {code[anchors[0]]['addr']:#06x})")
            for i in body:
                where = f"{os.path.basename(i['src'][0])}:{i['src'][1]}" if i["src"] else ""
                print(f"  {i['addr']:#06x} {i['guard']:6s} {i['op']:24s} {i['args'][:60]:60s} {where}")
    shutil.rmtree(out, ignore_errors=True)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fast-math", nargs="+", default=[], choices=sorted(MODULES), metavar="MODULE",
                        help="compile these modules (momentum, kinematics, damage) with fast_math")
    parser.add_argument("--no-fast-math", nargs="+", default=[], choices=sorted(MODULES), metavar="MODULE",
                        help="compile these modules without fast_math (where the source turns it on)")
    parser.add_argument("--json", metavar="PATH", help="also write the numbers as JSON, a dict per kernel")
    parser.add_argument("--listing", action="store_true", help="print the SASS of each loop's table path")
    args = parser.parse_args()
    wp.config.quiet = True
    for name in args.fast_math + args.no_fast_math:
        wp.set_module_options({"fast_math": name in args.fast_math}, module=MODULES[name])
    fast = [name for name, module in MODULES.items() if wp.get_module_options(module).get("fast_math")]
    results, source = measure(args.listing), source_state()
    print(f"\nsm_90, warp {wp.__version__}, kernels at {source}, fast_math on: {', '.join(fast) or 'none'}; "
          "one pair-loop iteration on the table path, static:\n")
    print("| kernel | regs | kernel instr | loop instr | LDG (32/64/128) | .CONSTANT | FCHK | CALL | MUFU "
          "| grid excluded |\n|---|---:|---:|---:|---|---:|---:|---:|---|---:|")
    for name, r in results.items():
        print(f"| {name} | {r['registers']} | {r['total_instructions']} | {r['instructions']} | {r['ldg']} "
              f"({r['ldg_32']}/{r['ldg_64']}/{r['ldg_128']}) | {r['ldg_constant']} | {r['fchk']} | {r['call']} | "
              f"{' '.join(f'{op} {n}' for op, n in r['mufu'].items()) or '-'} | {r['grid_excluded']} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({name: dict(arch=90, warp=wp.__version__, source=source,
                                  fast_math=name.split(".")[0] in fast, **r) for name, r in results.items()},
                      f, indent=2)


if __name__ == "__main__":
    main()
