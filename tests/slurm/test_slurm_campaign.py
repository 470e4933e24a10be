"""A campaign through a real one-node Slurm (tests/slurm/start_cluster.sh): `bedload campaign --slurm`.

Two runs of one case (tests/slurm/slurm_smoke.toml), jobs of a 2 min walltime whose runs stop with a
checkpoint 90 s before it (30 s per job): every run needs several jobs. The test cancels the job of one run with scancel,
interrupts the campaign on the submitting host (SIGINT) and starts it again. Both runs must end on the same
bits as the same case run here without interruption, within 2 % of their Shields target, with the resumes
counted in summary.csv, no job left in the queue after the interrupt or at the end, and a third start must run
nothing. Skipped only where Slurm cannot start (not root, no packages, a daemon that does not come up), with
the reason. Needs the whole machine (2 cores): `make test-slurm`, which `make test-slow` runs after the other
slow tests.
"""

from __future__ import annotations

import csv
import datetime
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from bedload.slurm import job_name_for

HERE = Path(__file__).resolve().parent
CAMPAIGN = HERE / "slurm_smoke.toml"
BEDLOAD = Path(sys.executable).with_name("bedload")
WALLTIME, MARGIN = "2", "90"         # 2 min jobs whose runs stop 90 s before the end: a run needs several jobs

pytestmark = [pytest.mark.slow, pytest.mark.slurm]

REFERENCE = """
import sys
from bedload.campaign.execute import execute_run
from bedload.campaign.runner import _spec_payload
from bedload.campaign.spec import load_campaign
campaign = load_campaign(sys.argv[1])
row = execute_run(_spec_payload(campaign.runs[0], campaign), sys.argv[2], "cpu", campaign.targeting_rtol)
assert row["status"] == "done", row
"""


@pytest.fixture(scope="module")
def slurm():
    """A one-node Slurm started by tests/slurm/start_cluster.sh, stopped afterwards (what it started)."""
    if os.geteuid() != 0:
        pytest.skip("Slurm test: needs root to install and start munge, slurmctld and slurmd")
    started = subprocess.run(["bash", str(HERE / "start_cluster.sh")], capture_output=True, text=True, timeout=900)
    if started.returncode != 0:
        pytest.skip(f"Slurm test: Slurm could not start: {started.stderr.strip() or started.stdout.strip()}")
    yield started.stdout.strip()
    subprocess.run(["bash", str(HERE / "stop_cluster.sh")], capture_output=True, text=True, timeout=120)


def _queue(name: str) -> list[str]:
    return subprocess.run(["squeue", "-h", "-n", name, "-o", "%i %T"], capture_output=True, text=True,
                          check=True).stdout.split("\n")[:-1]


def _log(out: Path, run: str) -> list[str]:
    path = out / "runs" / run / "log.txt"
    return path.read_text().splitlines() if path.is_file() else []


def _wait(condition, timeout: float, what: str, procs=()):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        for proc in procs:
            if proc.poll() is not None:
                raise AssertionError(f"{what}: {proc.args[:3]} ended first (status {proc.returncode})")
        time.sleep(0.5)
    raise AssertionError(f"{what}: not within {timeout:g} s")


def _current_job(lines: list[str]) -> tuple[str, int] | None:
    """(Slurm job id, lines after it) of the last 'on Slurm job N' line of a run log."""
    for i in range(len(lines) - 1, -1, -1):
        match = re.search(r"on Slurm job (\d+):", lines[i])
        if match:
            return match.group(1), len(lines) - 1 - i
    return None


def _seconds_to_walltime_stop(lines: list[str], after: int) -> float:
    """Seconds from now to the walltime stop that the run's current job announced (its 'on Slurm job N: stops
    with a checkpoint at HH:MM:SS' line, ``after`` lines from the end, local time); 0 once the job has written
    that stop's checkpoint, infinity when it announced none."""
    if any("walltime: checkpoint written" in line for line in lines[len(lines) - after:]):
        return 0.0
    line = lines[len(lines) - 1 - after]
    stamp, stop = re.match(r"(\S+)", line), re.search(r"stops with a checkpoint at (\d\d):(\d\d):(\d\d)", line)
    if not (stamp and stop):
        return float("inf")
    logged = datetime.datetime.fromisoformat(stamp.group(1))
    deadline = logged.replace(hour=int(stop.group(1)), minute=int(stop.group(2)), second=int(stop.group(3)))
    if deadline < logged - datetime.timedelta(hours=12):      # the stop falls after midnight
        deadline += datetime.timedelta(days=1)
    return (deadline - datetime.datetime.now()).total_seconds()


def _same_bits(a: Path, b: Path) -> int:
    """Assert that two netCDF files hold the same variables with the same bits; returns how many were compared."""
    with xr.open_dataset(a, engine="h5netcdf") as x, xr.open_dataset(b, engine="h5netcdf") as y:
        assert set(x.variables) == set(y.variables)
        for name in x.variables:
            np.testing.assert_array_equal(x[name].values, y[name].values, err_msg=f"{a} {name}")
        return len(x.variables)


def test_campaign_on_slurm_survives_walltime_scancel_and_restart(slurm, tmp_path):
    out, ref = tmp_path / "campaign", tmp_path / "reference"
    name = job_name_for(out)
    command = [str(BEDLOAD), "campaign", str(CAMPAIGN), "--out", str(out), "--slurm", "--walltime", WALLTIME,
               "--walltime-margin", MARGIN, "--jobs", "2", "--memory", "1GB"]
    started = time.monotonic()
    reference = subprocess.Popen([sys.executable, "-c", REFERENCE, str(CAMPAIGN), str(ref)],
                                 stdout=subprocess.DEVNULL, stderr=open(tmp_path / "reference.log", "w"))
    first = subprocess.Popen(command, stdout=open(tmp_path / "first.log", "w"), stderr=subprocess.STDOUT,
                             cwd=tmp_path, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    procs = [first, reference]
    try:
        # 1. scancel the job of run "scancel" while it runs with a checkpoint on disk, well before its own
        #    walltime stop (a job that starts late on a loaded machine may reach that stop within seconds)
        def running_job():
            lines = _log(out, "scancel")
            job = _current_job(lines)
            if not job or job[1] < 2 or not (out / "runs/scancel/checkpoint.npz").is_file():
                return None
            return job[0] if _seconds_to_walltime_stop(lines, job[1]) > 10.0 else None

        cancelled = _wait(running_job, 600, "run 'scancel' running under Slurm", [first])
        subprocess.run(["scancel", cancelled], check=True)
        # 2. interrupt the campaign once run "walltime" was stopped by a walltime and resumed in another job
        def resumed_after_walltime():
            lines = _log(out, "walltime")
            stops = [i for i, line in enumerate(lines) if "walltime: checkpoint written" in line]
            return stops and any("resumed at t =" in line for line in lines[stops[0]:])

        _wait(resumed_after_walltime, 600, "run 'walltime' resumed after its walltime", [first])
        first.send_signal(signal.SIGINT)                   # Ctrl-C on the submitting host
        assert first.wait(timeout=90) == 130, (tmp_path / "first.log").read_text()[-2000:]   # KeyboardInterrupt
        interrupted_queue = _queue(name)
        assert interrupted_queue == [], f"jobs left after the interrupt: {interrupted_queue}"
        # 3. start again: it goes on to the end
        second = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=1800)
        assert second.returncode == 0, second.stdout[-3000:] + second.stderr[-3000:]
        assert _queue(name) == [], "jobs left at the end"
        # 4. a third start runs nothing
        third = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert third.returncode == 0 and "(2 were already complete)" in third.stdout + third.stderr
        assert _queue(name) == []
        campaign_seconds = time.monotonic() - started
        assert reference.wait(timeout=1800) == 0, (tmp_path / "reference.log").read_text()[-3000:]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
        subprocess.run(["scancel", "--name", name], capture_output=True)

    rows = {row["name"]: row for row in csv.DictReader(open(out / "summary.csv"))}
    report = [f"campaign through Slurm: {campaign_seconds:.0f} s"]
    for run in ("walltime", "scancel"):
        row = rows[run]
        assert row["status"] == "done", row
        theta, target = float(row["shields"]), float(row["shields_target"])
        assert abs(theta / target - 1) < 0.02, (run, theta, target)
        assert int(row["resumed"]) >= 1, row
        compared = sum(_same_bits(out / "runs" / run / f, ref / "runs" / "walltime" / f)
                       for f in ("profiles.nc", "timeseries.nc"))
        report.append(f"{run}: theta {theta:.4f} (target {target:g}), resumed {row['resumed']} times, "
                      f"{compared} variables bit-identical to the uninterrupted run")
    # a walltime stop after some simulated time, and the resume from exactly there in the next job
    stops = [float(m.group(1)) for line in _log(out, "walltime")
             if (m := re.search(r"t = +([0-9.]+) s  walltime: checkpoint written", line))]
    resumes = [float(m.group(1)) for line in _log(out, "walltime") if (m := re.search(r"resumed at t = ([0-9.]+) s", line))]
    assert any(t >= 1.0 and t in resumes for t in stops), (stops, resumes)
    report.append(f"walltime stops at t = {', '.join(f'{t:g}' for t in stops)} s; resumes at "
                  f"{', '.join(f'{t:g}' for t in resumes)} s")
    # the cancelled job's part of the scancel log: no walltime stop in it, and the run resumed after it
    lines = _log(out, "scancel")
    at = next(i for i, line in enumerate(lines) if f"on Slurm job {cancelled}:" in line)
    after = lines[at + 1:]
    end = next((i for i, line in enumerate(after) if "resumed at t =" in line), None)
    assert end is not None, "no resume after the scancel"
    assert not any("walltime: checkpoint written" in line for line in after[:end]), "job ended by its walltime"
    report.append(f"scancel of job {cancelled}: {after[end].split('  ', 1)[1].split(' from ')[0]}")
    print("\n".join(report))
