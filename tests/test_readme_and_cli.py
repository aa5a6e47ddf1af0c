import re
import subprocess
import sys
from pathlib import Path

import pytest

from phasemp import cli

ROOT = Path(__file__).resolve().parent.parent


def test_the_readme_example_runs():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S)
    assert block is not None
    code = block.group(1)
    assert len([line for line in code.splitlines() if line.strip()]) <= 10
    exec(compile(code, "README.md", "exec"), {})


def test_the_readme_quick_start_is_the_two_make_targets():
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("##", 1)[0]
    commands = re.findall(r"^make \w+", quick, re.M)
    assert commands == ["make demo", "make test"]


def test_reproduce_runs_an_example_and_prints_its_table(tmp_path, capsys):
    assert cli.main(["reproduce", "--out", str(tmp_path), "--only", "fig1_features_and_phase"]) == 0
    out = capsys.readouterr().out
    assert "Fig. 1" in out and "basis condition number" in out
    assert (tmp_path / "fig1_features_and_phase.png").stat().st_size > 10_000


def test_reproduce_refuses_an_unknown_example(tmp_path, capsys):
    assert cli.main(["reproduce", "--out", str(tmp_path), "--only", "fig99"]) == 2
    assert "fig1_features_and_phase" in capsys.readouterr().out


def test_every_listed_example_exists_and_exposes_run():
    for stem, _ in cli.EXAMPLES:
        path = ROOT / "examples" / f"{stem}.py"
        if not path.exists():
            pytest.fail(f"examples/{stem}.py is listed in phasemp.cli.EXAMPLES but missing")
        assert "def run(out_dir: Path" in path.read_text()


def test_python_dash_m_phasemp_shows_its_commands():
    out = subprocess.run(
        [sys.executable, "-m", "phasemp", "--help"], capture_output=True, text=True, check=True
    ).stdout
    assert "reproduce" in out
