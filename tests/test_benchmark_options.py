"""The analysis benchmarks refuse bad options before any work: one line naming the option and its allowed
range on stderr, exit status 2 (the standard of every command; benchmarks/segregation_law.py,
segregation_predict.py, yade_bidisperse.py)."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
RUNS = str(Path(__file__).resolve().parents[1] / "docs" / "validation" / "segregation_law_r1p5_f1")


def refused(script: str, *args: str) -> str:
    """The one line ``script`` prints when it refuses ``args`` (exit 2 asserted)."""
    done = subprocess.run([sys.executable, script, *args], cwd=BENCHMARKS, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, (done.returncode, done.stderr[-500:])
    assert "Traceback" not in done.stderr
    return done.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("script, args, says", [
    ("segregation_law.py", ["--log-ratio", "1"], "--log-ratio: must be > 1"),
    ("segregation_law.py", ["--log-ratio", "nan"], "--log-ratio: must be > 1"),
    ("segregation_law.py", ["--resamples", "50"], "--resamples: must be >= 100"),
    ("segregation_law.py", ["--inertial", "instant"], "--inertial"),
    ("segregation_predict.py", ["--profile-weight", "-1"], "--profile-weight: must be finite and >= 0"),
    ("segregation_predict.py", ["--profile-weight", "inf"], "--profile-weight: must be finite and >= 0"),
    ("segregation_predict.py", ["--initial", "0.6,1.4"], "--initial: three or four positive numbers"),
    ("segregation_predict.py", ["--initial", "0.6,-1,0.5"], "--initial: three or four positive numbers"),
    ("segregation_predict.py", ["--initial", "0.6,x,0.5"], "--initial: three or four positive numbers"),
    ("segregation_predict.py", ["--loose-top", "0"], "--loose-top: must be in (0, 0.5]"),
    ("segregation_predict.py", ["--loose-top", "nan"], "--loose-top: must be in (0, 0.5]"),
])
def test_bad_values_are_refused_in_one_line(script, args, says, tmp_path):
    report = tmp_path / "report.json"
    line = refused(script, RUNS, *args, "--json", str(report))
    assert says in line and line.startswith("usage") is False
    assert not report.exists()                      # refused before any work: nothing written


def test_an_unwritable_output_is_refused_before_the_work(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for script in ("segregation_law.py", "segregation_predict.py"):
        for flag in ("--json", "--md", "--figure"):
            line = refused(script, RUNS, flag, str(blocker / "out.x"))
            assert flag in line, line


def test_yade_bidisperse_refuses_an_unknown_start():
    line = refused("yade_bidisperse.py", "--out", "Y", "--start", "cold")
    assert "--start" in line and "settled" in line


def test_segregation_speed_refuses_bad_options(tmp_path):
    assert "--repeat: must be >= 1" in refused("segregation_speed.py", "--repeat", "0")
    assert "not a run directory" in refused("segregation_speed.py", str(tmp_path))
