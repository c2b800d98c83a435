"""Each bad input of tests/bad_input_cases.py: exit code 2, exactly one stderr line naming the
value and what is allowed, no traceback, nothing written; and docs/bad_inputs.md says the same."""

from pathlib import Path

import pytest

from bad_input_cases import SCENARIO_CASES, prepare
from warpsph.cli import main

DOC = Path(__file__).resolve().parent.parent / "docs" / "bad_inputs.md"


ALL = [(scenario, *case) for scenario, cases in SCENARIO_CASES.items() for case in cases]


def run_case(scenario, args, config_text, tmp_path, capsys):
    """Run one case in a scratch directory; returns (exit code, stderr lines, stdout, files before, after)."""
    argv = prepare(tmp_path, args, config_text)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    capsys.readouterr()
    code = main(["scenario", scenario, *argv])
    captured = capsys.readouterr()
    after = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    return code, captured.err.strip().splitlines(), captured.out, before, after


@pytest.mark.parametrize("scenario,description,args,config_text,fragment", ALL, ids=[f"{c[0]}: {c[1]}" for c in ALL])
def test_bad_input_is_refused_in_one_line(scenario, description, args, config_text, fragment, tmp_path, capsys):
    code, err, out, before, after = run_case(scenario, args, config_text, tmp_path, capsys)
    assert code == 2
    assert len(err) == 1 and err[0].startswith("warpsph: error: ") and "Traceback" not in err[0]
    assert fragment in err[0]
    assert out == ""
    assert after == before  # nothing written, not even an empty output directory


def test_at_least_25_kinds_are_covered():
    for cases in SCENARIO_CASES.values():
        assert len({c[0] for c in cases}) == len(cases)
    assert len(SCENARIO_CASES["bar"]) >= 25


def test_the_docs_table_lists_every_case():
    text = DOC.read_text()
    for scenario, description, _, _, fragment in ALL:
        row = next((line for line in text.splitlines() if line.startswith(f"| {scenario} | {description} |")), None)
        assert row is not None, f"docs/bad_inputs.md lacks {description!r}: run python tools/bad_input_table.py"
        assert fragment.replace("|", "\\|") in row
