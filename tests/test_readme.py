"""The README's quickstart runs as written, and its set-up commands are .ci/run's."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quickstart() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quickstart", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_quickstart_is_short_and_runs(capsys):
    code = quickstart()
    assert len(code.strip().splitlines()) <= 25
    exec(compile(code, "README quickstart", "exec"), {})
    out = capsys.readouterr().out
    assert "torque at the end" in out
    value = float(out.strip().splitlines()[-1].split(":")[-1])
    assert 0.01 < value < 0.5  # the push really moved the aperiodic part


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = "python -m pip install '.[test]' && python -m pytest"
    assert command in readme
    assert command in ci
