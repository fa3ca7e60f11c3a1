"""The README's Python examples run as written and print what they claim."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_examples():
    """The README carries the quick example and the user-loop example."""
    assert len(_python_blocks()) >= 2


def test_quick_example_runs_and_matches_closed_form():
    """The quick example runs and reports a deviation from the closed form below 1e-8."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_python_blocks()[0], "README-quick-example", "exec"), {})
    text = out.getvalue()
    m = re.search(r"max deviation from the closed form over the run: ([0-9.e+-]+)", text)
    assert m, text
    assert float(m.group(1)) < 1e-8


def test_user_loop_example_converges():
    """The hand-written 1 kHz loop on the wrist brings the orientation error below 1e-2 deg."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(_python_blocks()[1], "README-user-loop", "exec"), {})
    m = re.search(r"orientation error after \d+ s: ([0-9.e+-]+) deg", out.getvalue())
    assert m, out.getvalue()
    assert float(m.group(1)) < 1e-2
