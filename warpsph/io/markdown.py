"""Markdown for the generated reports (docs/validation.md, docs/benchmarks.md)."""

from __future__ import annotations


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A pipe table's lines: the header, its rule, then one line a row."""
    return ["| " + " | ".join(cells) + " |" for cells in [header, ["---"] * len(header), *rows]]
