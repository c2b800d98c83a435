"""Write docs/bad_inputs.md: every bad-input case of tests/bad_input_cases.py and the message
warpsph actually prints for it. Run from the repository root: python tools/bad_input_table.py"""

import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

root = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(root / "tests"))

from bad_input_cases import CASES  # noqa: E402

from warpsph.cli import main  # noqa: E402


def message(args, config_text) -> tuple[int, str]:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "file").write_text("not a directory")
        (tmp / "existing-run").mkdir()
        (tmp / "existing-run" / "run.json").write_text(json.dumps({"status": "completed"}))
        config = tmp / "case.toml"
        if config_text is not None:
            config.write_text(config_text)
        fill = {"file": str(tmp / "file"), "run": str(tmp / "existing-run"), "tmp": str(tmp), "config": str(config)}
        argv = [a.format(**fill) for a in args]
        if "--out" not in argv:
            argv += ["--out", str(tmp / "out")]
        if "--device" not in argv:
            argv += ["--device", "cpu"]
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(["scenario", "bar", *argv])
        text = err.getvalue().strip().replace(str(tmp), "TMP")
        return code, text


def main_table() -> None:
    lines = ["# Bad input and what warpsph says", "",
             "Every case below is a test (`tests/test_bad_input.py`): exit code 2, exactly this one line on stderr, "
             "no traceback, nothing written. Regenerate with `python tools/bad_input_table.py`. `TMP` stands for the "
             "test's scratch directory; a scenario file's text is shown where the case uses one.", "",
             "| kind of bad input | arguments to `warpsph scenario bar` | scenario file | message | exit |",
             "| --- | --- | --- | --- | --- |"]
    for description, args, config_text, _ in CASES:
        code, text = message(args, config_text)
        shown = " ".join(a if a else "''" for a in args).replace("{config}", "case.toml").replace("{", "").replace("}", "")
        toml = "" if config_text is None else f"`{config_text.strip()}`"
        cell = text.replace("|", "\\|")
        lines.append(f"| {description} | `{shown}` | {toml} | {cell} | {code} |")
    (root / "docs" / "bad_inputs.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(root / "docs" / "bad_inputs.md")


if __name__ == "__main__":
    main_table()
