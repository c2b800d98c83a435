"""A run names the commit it ran (run.json's source_commit): in a git checkout, the checkout's HEAD."""

import subprocess
from pathlib import Path

import pytest

from warpsph.io.provenance import source_commit

ROOT = Path(__file__).resolve().parents[1]


def test_a_checkout_names_its_head(monkeypatch):
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    monkeypatch.delenv("WARPSPH_SOURCE_COMMIT", raising=False)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    if not head:
        pytest.skip("git cannot read this checkout")
    named = source_commit()
    assert named is not None and named.split("+")[0] == head
