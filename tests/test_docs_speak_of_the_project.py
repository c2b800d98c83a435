"""The docs and the code speak of the project, not of the day its work was done.

A result is named by its commit and its machine or card, a measurement by what was measured,
and what is not yet measured or run is a limitation stated plainly. So no passage may tell how
a result was obtained: sessions, leases, device calls, machine starts, cool-downs, or an issue
number as the name of or reason for a piece of work ("issue 15", "the issue's 5%").

Scanned: the Markdown pages as a whole; in Python files only the string literals (docstrings,
help texts, the report generators' text) and the comments; shell scripts and TOML files as a
whole. Paths of result files that hold an issue number (``docs/results/issue15/``) are names
of files, not prose, and do not match: the label needs a space before its number.

Roots are ratcheted: ``ROOTS_CLEAN`` must have no phrase; ``ROOTS_PENDING`` are counted and
named in the failure message but not asserted yet. Move a root to ``ROOTS_CLEAN`` once it is
clean. A file belongs to the longest root that contains it.
"""

from __future__ import annotations

import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

ROOTS_CLEAN = ["docs", "README.md", "docs/guide.md", "docs/examples", "warpsph", "kernels", "scenarios", "tools"]
"""Asserted: ``docs`` is its top-level pages, docs/*.md (docs/results/ and the figures are not prose)."""
ROOTS_PENDING: list[str] = []
"""Counted, not yet asserted: to be moved to ROOTS_CLEAN once each is clean (docs/guide.md is the
README's long form, being moved out of it)."""

PHRASES = re.compile(
    r"\b(?:"
    r"sessions?"
    r"|leases?d?"
    r"|(?:device|gpu)\s+calls?"
    r"|cool[-\s]?downs?"
    r"|machine\s+starts?"
    r"|could\s+not\s+be\s+started"
    r"|no\s+gpu\s+could\s+be\s+had"
    r"|issues?\s+#?\d+"  # an issue number as a label: "issue 15", "issue #4", "issues 14"
    r"|the\s+issue['’]s"  # the issue as the source of a requirement: "the 0.5% bar"
    r")\b",
    re.IGNORECASE)
"""The phrases that tell the story of a day's work. Word boundaries keep "tissue 5", "release",
"please" and the path ``issue15/`` out; whitespace may be a line break (prose is wrapped)."""

ALLOWED: dict[str, tuple[str, ...]] = {}
"""Per file (a path from the repository root), the phrases (lower case, single-spaced) that are
legitimately about the project there, such as a library's own "session" object. None is needed
today; keep this short."""

TEXT_SUFFIXES = (".md", ".py", ".sh", ".toml")


def files_of(root: str) -> list[Path]:
    path = ROOT / root
    if root == "docs":
        return sorted(path.glob("*.md"))
    if path.is_file():
        return [path]
    return sorted(p for p in path.rglob("*")
                  if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts)


def root_of(path: Path) -> str:
    """The longest root that holds the file (docs/guide.md is pending inside the clean docs)."""
    rel = path.relative_to(ROOT).as_posix()
    owners = [r for r in ROOTS_CLEAN + ROOTS_PENDING if rel == r or rel.startswith(r + "/")]
    return max(owners, key=len)


def prose(path: Path) -> list[tuple[int, str]]:
    """(first line, text) of each piece a reader reads: a Python file's strings and comments, any
    other file whole. A Python file that does not tokenize (mid-edit) is read whole."""
    text = path.read_text(encoding="utf-8")
    if path.suffix != ".py":
        return [(1, text)]
    kinds = {tokenize.STRING, tokenize.COMMENT, getattr(tokenize, "FSTRING_MIDDLE", tokenize.STRING)}
    try:
        return [(tok.start[0], tok.string) for tok in tokenize.generate_tokens(io.StringIO(text).readline)
                if tok.type in kinds]
    except (tokenize.TokenError, SyntaxError):
        return [(1, text)]


def phrases_in(text: str) -> list[tuple[int, str]]:
    """(line offset within the text, phrase lower-cased and single-spaced) of each match."""
    return [(text.count("\n", 0, m.start()), " ".join(m.group(0).lower().split()))
            for m in PHRASES.finditer(text)]


def violations(roots: list[str]) -> dict[str, dict[str, list[str]]]:
    """root -> file -> ['LINE: phrase', ...], the allowed phrases left out; files are counted in
    their own root only."""
    found: dict[str, dict[str, list[str]]] = {root: {} for root in roots}
    for root in roots:
        for path in files_of(root):
            if root_of(path) != root:
                continue
            rel = path.relative_to(ROOT).as_posix()
            hits = [f"{line + offset}: {phrase}" for line, text in prose(path)
                    for offset, phrase in phrases_in(text) if phrase not in ALLOWED.get(rel, ())]
            if hits:
                found[root][rel] = hits
    return found


def counts(found: dict[str, dict[str, list[str]]]) -> dict[str, int]:
    return {root: sum(len(hits) for hits in per_file.values()) for root, per_file in found.items()}


@pytest.mark.parametrize("text, expected", [
    ("measured in the session of 2026-12-15", ["session"]),
    ("in the one short lease this session got", ["lease", "session"]),
    ("7 calls were refused during a\ncool-down; 10 machine starts failed", ["cool-down", "machine starts"]),
    ("a cooldown, a cool down", ["cooldown", "cool down"]),
    ("docs moved aside for a device\ncall", ["device call"]),
    ("No GPU could\nbe had", ["no gpu could be had"]),
    ("No H100 could not be started", ["could not be started"]),
    ("## The pair-loop diet (issue 15)", ["issue 15"]),
    ("Issue #4's targets, issues 14", ["issue #4", "issues 14"]),
    ("the issue's 0.5% bar", ["the issue's"]),
    ("a tissue 5 mm thick; the release of energy; please see", []),
    ("bound by instruction issue, not by memory", []),
    ("`docs/results/issue15/sass/`, `bench_cpu_3d8b293_issue15_before.json`", []),
    ("the elastic energy released; a leaseholder", []),
])
def test_the_phrases_are_matched_as_words(text, expected):
    assert [phrase for _, phrase in phrases_in(text)] == expected


def test_docs_tell_no_story_of_a_days_work():
    found = violations(ROOTS_CLEAN + ROOTS_PENDING)
    clean = {root: found[root] for root in ROOTS_CLEAN}
    listed = [f"{rel}:{hit}" for per_file in clean.values() for rel, hits in per_file.items() for hit in hits]
    pending = ", ".join(f"{root} {n}" for root, n in counts({r: found[r] for r in ROOTS_PENDING}).items())
    assert not listed, ("state the fact about the project instead (the commit and the machine of a result, what "
                        "was measured, what is not yet measured), or allow a phrase that is about the project in "
                        "ALLOWED:\n  " + "\n  ".join(listed)
                        + f"\n(pending roots, not asserted yet: {pending})")
