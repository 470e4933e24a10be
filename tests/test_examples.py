"""Smoke test of every script in examples/python/: it finishes and writes the files its docstring lists
under "Writes:" (relative to the output directory given as its argument)."""

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "python"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


def promised_files(script: Path) -> list[str]:
    """The file names after "Writes:" in the module docstring (comma separated, may continue on the
    following indented lines)."""
    doc = ast.get_docstring(ast.parse(script.read_text())) or ""
    lines = doc.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("Writes:")), None)
    if start is None:
        return []
    text = [lines[start].removeprefix("Writes:")]
    for line in lines[start + 1:]:
        if not line.startswith(" ") or not line.strip():
            break
        text.append(line)
    return [name.strip() for name in ",".join(text).split(",") if name.strip()]


def test_there_are_examples_and_each_says_what_it_writes():
    assert len(SCRIPTS) >= 5
    for script in SCRIPTS:
        assert promised_files(script), f"{script.name}: no 'Writes:' line in its docstring"


FAST_EXAMPLES = {"clear_water"}          # the others run coupled or EE sweeps: 7-25 s each, marked slow


@pytest.mark.parametrize("script", [pytest.param(s, id=s.stem, marks=() if s.stem in FAST_EXAMPLES else pytest.mark.slow)
                                    for s in SCRIPTS])
def test_example_runs_and_writes_what_it_says(script, tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, MPLBACKEND="Agg")
    started = time.perf_counter()
    result = subprocess.run([sys.executable, str(script), str(out)], capture_output=True, text=True,
                            cwd=tmp_path, env=env, timeout=240)
    wall = time.perf_counter() - started
    assert result.returncode == 0, result.stderr[-3000:]
    for name in promised_files(script):
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, f"{script.name} did not write {name}"
    print(f"{script.name}: {wall:.1f} s")
