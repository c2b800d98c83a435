"""docs/cli.md is what the parsers give (warpsph report cli): a flag added, renamed or given
another default or help text fails here until the page is regenerated."""

from pathlib import Path

from warpsph.cli.reference import cli_markdown

ROOT = Path(__file__).resolve().parents[1]


def test_the_committed_cli_reference_is_what_the_parsers_give():
    assert (ROOT / "docs" / "cli.md").read_text(encoding="utf-8") == cli_markdown(), \
        "docs/cli.md is stale: run `warpsph report cli`"


def test_the_reference_lists_every_flag_of_every_scenario():
    from warpsph.cli.parser import build_parser

    text = cli_markdown()
    parser = build_parser()
    for name, scenario_parser in parser.scenario_parsers.items():
        assert f"### warpsph scenario {name}" in text
        for action in scenario_parser._actions:
            for flag in action.option_strings if action.dest != "help" else ():
                assert f"`{flag}`" in text, (name, flag)
