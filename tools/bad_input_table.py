"""Write docs/bad_inputs.md: every bad-input case of tests/bad_input_cases.py and the message
warpsph actually prints for it. Run from the repository root: python tools/bad_input_table.py"""

import contextlib
import io
import sys
import tempfile
from pathlib import Path

root = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(root / "tests"))

from bad_input_cases import SCENARIO_CASES, prepare  # noqa: E402

from warpsph.cli import main  # noqa: E402


def message(scenario, args, config_text) -> tuple[int, str]:
    with tempfile.TemporaryDirectory() as tmp:
        argv = prepare(tmp, args, config_text)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(["scenario", scenario, *argv])
        return code, err.getvalue().strip().replace(str(tmp), "TMP")


def main_table() -> None:
    lines = ["# Bad input and what warpsph says", "",
             "Every case below is a test (`tests/test_bad_input.py`): exit code 2, exactly this one line on stderr, "
             "no traceback, nothing written. Regenerate with `python tools/bad_input_table.py`. `TMP` stands for the "
             "test's scratch directory; a scenario file's text is shown where the case uses one.", "",
             "| scenario | kind of bad input | arguments after `warpsph scenario NAME` | scenario file | message | "
             "exit |",
             "| --- | --- | --- | --- | --- | --- |"]
    cases = [(scenario, *case) for scenario, listed in SCENARIO_CASES.items() for case in listed]
    for scenario, description, args, config_text, _ in cases:
        code, text = message(scenario, args, config_text)
        shown = " ".join(a if a else "''" for a in args).replace("{config}", "case.toml").replace("{", "").replace("}", "")
        toml = "" if config_text is None else "<br>".join(f"`{line}`" for line in config_text.strip().splitlines())
        cell = text.replace("|", "\\|")
        lines.append(f"| {scenario} | {description} | `{shown}` | {toml} | {cell} | {code} |")
    (root / "docs" / "bad_inputs.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(root / "docs" / "bad_inputs.md")


if __name__ == "__main__":
    main_table()
