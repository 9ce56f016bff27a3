"""Every example runs headless (short settings) and writes what it promises."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run_script(path: Path, argv: list[str]) -> None:
    old = sys.argv
    sys.argv = [str(path), *argv]
    try:
        with pytest.raises(SystemExit) as exit_info:
            runpy.run_path(str(path), run_name="__main__")
        assert exit_info.value.code == 0
    finally:
        sys.argv = old


def test_dual_xyz_grasp_quick(tmp_path, capsys):
    out = tmp_path / "out"
    run_script(
        EXAMPLES / "dual_xyz_grasp.py", ["--out", str(out), "--quick", "--quiet"]
    )
    printed = capsys.readouterr().out
    assert "conventional:" in printed and "proposed:" in printed
    summary = json.loads((out / "summary.json").read_text())
    for name in ("fig_conventional.png", "fig_proposed.png", "fig_push_comparison.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    html = (out / "dual_xyz_grasp.html").read_text()
    assert "<script" in html and len(html) > 100_000
    prop = summary["methods"]["proposed"]
    conv = summary["methods"]["conventional"]
    # the measured claim of the paper: more compliance under the push
    assert prop["compliance_m_per_N"]["x"] > 3 * conv["compliance_m_per_N"]["x"]
    assert prop["tasks_realized"] > conv["tasks_realized"]


def test_every_example_script_is_tested():
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    tested = {"dual_xyz_grasp.py"}
    assert set(scripts) <= tested, f"untested example scripts: {set(scripts) - tested}"
