"""``bedload run``: a coupled run in a directory, with checkpoints, resume, log and outputs.

RUN/case.toml        the resolved case
RUN/log.txt          what happened, with time stamps of simulated time
RUN/checkpoint.npz   the latest complete state (atomic); failed_checkpoint.npz after a failure
RUN/timeseries.nc    Qs, Qs*, theta for every fluid period
RUN/profiles.nc      the time-averaged profiles with standard errors (written only when complete)
RUN/vtk/             particle snapshots when output.vtk_period > 0
"""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Callable

from bedload.case import Case, load_case
from bedload.coupling.operations import (Checkpointer, HealthCheck, LogLine, ProfileSampler, Progress,
                                         SteadyState, TimeSeries, VTKWriter)
from bedload.coupling.outputs import profiles_dataset, timeseries_dataset
from bedload.coupling.simulation import CoupledSimulation
from bedload.errors import InputError
from bedload.io.atomic import write_netcdf, write_text
from bedload.io.checkpoint import load_state


class RunLog:
    """Appends lines to RUN/log.txt (and echoes them to ``echo`` when given)."""

    def __init__(self, path: Path, echo: Callable[[str], None] | None = None):
        self.path = path
        self.echo = echo

    def __call__(self, line: str) -> None:
        stamp = datetime.datetime.now().isoformat(timespec="seconds")
        with open(self.path, "a") as handle:
            handle.write(f"{stamp}  {line}\n")
        if self.echo:
            self.echo(line)


def schedule(sim: CoupledSimulation, out: Path, progress=None) -> None:
    """The standard operations of a run, in firing order."""
    sim.add(TimeSeries())
    sim.add(HealthCheck())
    sim.add(SteadyState(sim))
    sim.add(ProfileSampler(sim))
    sim.add(Checkpointer(sim))
    if sim.case.output.vtk_period > 0:
        sim.add(VTKWriter(sim, out / "vtk"))
    sim.add(LogLine(sim))
    if progress is not None:
        sim.add(Progress(sim, progress))


def _case_of(case_file: Path | Case) -> Case:
    """A case file's validated case (a :class:`Case` is taken as it is)."""
    return case_file if isinstance(case_file, Case) else load_case(case_file)


def prepare(case_file: Path | Case | None, out: Path, device: str = "cpu", resume: bool = False,
            averaging_duration: float | None = None, progress=None, echo=None) -> CoupledSimulation:
    """A simulation for ``out``: new (from ``case_file``, a path or a :class:`Case`) or resumed from
    ``out/checkpoint.npz``."""
    out = Path(out)
    checkpoint = out / "checkpoint.npz"
    if resume:
        if not checkpoint.is_file():
            raise InputError(f"--resume: {checkpoint} does not exist (start the run without --resume)")
        case = load_case(out / "case.toml")
        if case_file is not None and _case_of(case_file) != case:
            given = "the given case" if isinstance(case_file, Case) else case_file
            raise InputError(f"--resume: {given} differs from {out / 'case.toml'} of the run being resumed")
        log = RunLog(out / "log.txt", echo)
        sim = CoupledSimulation.from_state(case, load_state(checkpoint), device=device)
        sim.log = log
        log(f"resumed at t = {sim.time:.2f} s from {checkpoint}")
    else:
        if case_file is None:
            raise InputError("run: a case file is needed (or --resume)")
        case = _case_of(case_file)
        if averaging_duration is not None:
            case = case.with_updates(numerics={"averaging_duration": averaging_duration})
        if (out / "profiles.nc").exists() or checkpoint.exists():
            raise InputError(f"--out: {out} already holds a run; use --resume to continue it or another --out")
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "case.toml", case.to_toml())
        log = RunLog(out / "log.txt", echo)
        log(f"case {case.name} on {device}: {case.description}")
        sim = CoupledSimulation.create(case, device=device, log=log)
        sim.log = log
    sim.checkpoint_path = checkpoint
    schedule(sim, out, progress)
    sim.restore_operations()
    return sim


def finish(sim: CoupledSimulation, out: Path) -> dict[str, Path]:
    """Write the time series always, and the profiles when the averaging is complete."""
    written = {"timeseries": write_netcdf(timeseries_dataset(sim), out / "timeseries.nc")}
    sampler = next(op for op in sim.operations if isinstance(op, ProfileSampler))
    if sim.phase == "done":
        mean, err = sampler.averager.mean(), sampler.averager.stderr()
        samples = sampler.averager.n_samples
        written["profiles"] = write_netcdf(profiles_dataset(sim, mean, err, samples), out / "profiles.nc")
        sim.log(f"done: Qs* = {float(mean['qs_star']):.4g} +- {float(err['qs_star']):.2g}, "
                f"theta = {float(mean['shields']):.4g} +- {float(err['shields']):.2g}, "
                f"{sim.wall_time / max(sim.time, 1e-12):.2f} wall s per simulated s")
    return written


def run_case(case_file: Path | None, out: Path, device: str = "cpu", resume: bool = False,
             averaging_duration: float | None = None, until: float | None = None, progress=None,
             echo=None) -> tuple[CoupledSimulation, dict[str, Path]]:
    """Run (or resume) a case to completion or to the simulated time ``until``; returns the written files."""
    sim = prepare(case_file, out, device, resume, averaging_duration, progress, echo)
    try:
        sim.run(until=until)
    finally:
        written = finish(sim, Path(out))
    return sim, written


__all__ = ["run_case", "prepare", "finish", "Case"]
