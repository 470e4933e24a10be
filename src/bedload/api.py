"""The public Python API of bedload: what a script or a notebook calls (see docs/python-api.md).

    load_case(path_or_dict, **overrides)          -> Case          validated; dotted keys override fields
    clear_water(case)                             -> xr.Dataset    the clear-water column of the case
    run(case, out=None, device="cpu", ...)        -> RunResult     (profiles, timeseries) xr.Datasets
    CoupledSimulation(case, out=None, ...)        a coupled run to which you add your own operations
    analyze(run_or_dataset)                       -> xr.Dataset    rheology and momentum balance
    fit(runs, range=(1e-2, 3), ...)               -> dict          mu(I), phi(I) fit with intervals
    run_campaign(campaign, out, workers=None)     -> xr.Dataset    the summary, dimension ``run``
    bedload.twophase.solve(case, shields=None)    -> xr.Dataset    one steady Euler-Euler solution
    bedload.twophase.sweep(case, shields_values)  -> xr.Dataset    Qs*(theta), dimension ``case``

Everything returned is labelled xarray data (every variable with ``units`` and ``long_name``, the resolved
case in the ``case`` attribute), as in the files the command line writes. Nothing is printed unless asked
(``log=True`` or a callable); the progress bar of a coupled run shows in a terminal and stays quiet in a
notebook, in a pipe, or with ``progress=False``. Bad input raises :class:`bedload.errors.InputError` with
the same one-line message the command line prints (it exits with status 2 there).

The command line (``bedload.cli``) is a thin layer over these functions. Warp is imported only when a
coupled run is built, so ``import bedload`` stays fast.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, NamedTuple, Union

import numpy as np
import xarray as xr

from bedload.case import Case, case_from_dict, read_toml
from bedload.coupling.schedule import Operation as _InternalOperation
from bedload.coupling.schedule import Periodic, periods_in
from bedload.errors import InputError

__all__ = ["load_case", "clear_water", "run", "RunResult", "CoupledSimulation", "Operation", "Periodic",
           "analyze", "fit", "run_campaign", "twophase_solve"]

CaseLike = Union[Case, dict, str, os.PathLike]
ProgressLike = Union[bool, str, None, Callable[[float, float, float, float, str], None]]
LogLike = Union[bool, None, Callable[[str], None]]


# --------------------------------------------------------------------------------------------------------
# cases
# --------------------------------------------------------------------------------------------------------

def _set_dotted(data: dict, key: str, value: Any, source: str) -> None:
    """data["a"]["b"] = value for key "a.b" (or "a__b"); tables given as dicts are merged."""
    parts = key.replace("__", ".").split(".")
    if any(not p for p in parts):
        raise InputError(f"{source}: override '{key}': empty part in the dotted key (use e.g. 'channel.water_depth')")
    table = data
    for depth, part in enumerate(parts[:-1]):
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            where = ".".join(parts[:depth + 1])
            raise InputError(f"{source}: override '{key}': {where} is a value, not a table")
        table = nxt
    last = parts[-1]
    if isinstance(value, dict) and isinstance(table.get(last), dict):
        for sub, sub_value in value.items():
            _set_dotted(table[last], str(sub), sub_value, source)
    else:
        table[last] = value


def load_case(source: CaseLike, /, **overrides: Any) -> Case:
    """A validated :class:`~bedload.case.Case` from a TOML file, a dict or a Case, with overrides.

    ``source``: a path to a case file (see docs/case-files.md), a dict with the same tables, or a Case.
    ``overrides``: fields to replace, named by dotted keys (``**{"channel.water_depth": 12}``) or with a
    double underscore (``channel__water_depth=12``); a table may also be given as a dict
    (``channel={"water_depth": 12}``). Values follow the case-file rules: plain numbers are SI, strings carry
    units (``"6 mm"``), channel lengths are in particle diameters. Every default is resolved.

    Raises :class:`InputError` with one line naming the field and the allowed range (an unknown key, a wrong
    unit, a value out of range, a missing file), the same message ``bedload validate`` prints.
    """
    if isinstance(source, Case):
        data, label = source.to_dict(), "case"
    elif isinstance(source, dict):
        import copy

        data, label = copy.deepcopy(source), "case"
    elif isinstance(source, (str, os.PathLike)):
        data, label = read_toml(source, "case"), str(source)
    else:
        raise InputError(f"load_case: expected a case file path, a dict or a Case (got {type(source).__name__})")
    for key, value in overrides.items():
        _set_dotted(data, key, value, label)
    return case_from_dict(data, source=label)


def _as_case(case: CaseLike) -> Case:
    return case if isinstance(case, Case) else load_case(case)


def clear_water(case: CaseLike, cells: int | None = None) -> xr.Dataset:
    """The steady clear-water column of the case: the fluid alone, water depth H = channel.water_depth d,
    over a smooth fixed bed at z = 0.

    Returns ``vx_f`` (m/s), ``reynolds_stress`` and ``viscous_stress`` (Pa) on ``z`` (m above the bed,
    refined towards the wall) and the Shields number ``shields`` (-). ``cells``: fluid cells (default
    max(200, H / (d/20))).
    """
    from bedload.fluid.clear_water import clear_water_profile

    if cells is not None and not (isinstance(cells, int) and 10 <= cells <= 1_000_000):
        raise InputError(f"clear_water: cells must be an integer in [10, 1000000] (got {cells!r})")
    return clear_water_profile(_as_case(case), cells)


# --------------------------------------------------------------------------------------------------------
# printing: logs and the progress bar
# --------------------------------------------------------------------------------------------------------

def _in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    if shell is None or "ipykernel" not in sys.modules:
        return False
    try:
        return type(shell.get_ipython()).__name__ == "ZMQInteractiveShell"
    except Exception:  # noqa: BLE001 - any doubt: not a notebook
        return False


def _interactive_terminal() -> bool:
    """True when stderr is a terminal (not a pipe, a file, a notebook or a dumb terminal)."""
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False
    return tty and os.environ.get("TERM") != "dumb" and not _in_notebook()


def _check_progress(progress: ProgressLike) -> None:
    if not (progress in (True, False, None, "auto") or callable(progress)):
        raise InputError(f"progress: must be True, False, 'auto' or a callable (got {progress!r})")


def _check_log(log: LogLike) -> None:
    if not (log in (True, False, None) or callable(log)):
        raise InputError(f"log: must be True, False or a callable taking one line (got {log!r})")


class _RunBar:
    """The rich progress bar of a coupled run, on stderr (the command line's bar)."""

    def __init__(self, console=None):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        columns = [TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[sim]}"),
                   TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
        self.bar = Progress(*columns, console=console or Console(stderr=True), transient=False)
        self.task = None

    def __enter__(self):
        self.bar.start()
        self.task = self.bar.add_task("run", total=None, sim="")
        return self

    def __exit__(self, *exc):
        self.bar.stop()

    def update(self, t, t_end, qs_star, theta, phase):
        self.bar.update(self.task, completed=t, total=t_end, description=phase,
                        sim=f"t = {t:7.2f} / {t_end:.1f} s  Qs* = {qs_star:.3g}  theta = {theta:.3f}")

    def print(self, line: str) -> None:
        self.bar.console.print(line, markup=False, highlight=False, soft_wrap=True)


def _stderr_line(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------------------
# the coupled (Euler-Lagrange) run
# --------------------------------------------------------------------------------------------------------

class RunResult(NamedTuple):
    """What a coupled run returns: ``profiles, timeseries = bedload.run(case)``.

    ``profiles``: the time-averaged depth profiles (coordinate ``z`` in m from the domain bottom; phi,
    vx_p, vx_f, stresses, qs, qs_star, shields and their ``*_stderr``; see docs/coupling.md), or None when
    the run stopped (``until``) before its averaging was complete. ``timeseries``: qs (m2/s), qs_star and
    shields (-) on ``time`` (s), one value per fluid period.
    """

    profiles: xr.Dataset | None
    timeseries: xr.Dataset


class Operation:
    """Base class of your own operations on a :class:`CoupledSimulation` (after HOOMD-blue's custom actions).

    Subclass it and implement :meth:`act`, which receives the :class:`CoupledSimulation`; add it with
    ``sim.add(op, every=0.1)`` (simulated seconds, rounded to whole fluid periods) or set the attribute
    ``every`` (s) or ``trigger`` (a :class:`Periodic` counted in fluid periods) on the class. :meth:`finish`
    is called each time a call of :meth:`CoupledSimulation.run` ends, normally or not.
    """

    every: float | None = None
    trigger: Periodic | None = None

    def act(self, sim: "CoupledSimulation") -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def finish(self, sim: "CoupledSimulation") -> None:
        """Called when a run stops (normally or not)."""


class _Adapter(_InternalOperation):
    """Schedules a user operation (or a plain function of the simulation) on the internal simulation."""

    def __init__(self, target, trigger: Periodic, facade: "CoupledSimulation"):
        self.target = target
        self.trigger = trigger
        self.facade = facade

    def act(self, simulation) -> None:
        if hasattr(self.target, "act"):
            self.target.act(self.facade)
        else:
            self.target(self.facade)

    def finish(self, simulation) -> None:
        finish = getattr(self.target, "finish", None)
        if finish is not None and hasattr(self.target, "act"):
            finish(self.facade)


def _check_device(device: str) -> str:
    if not isinstance(device, str) or not (device in ("cpu", "cuda") or
                                           (device.startswith("cuda:") and device[5:].isdigit())):
        raise InputError(f"device: must be 'cpu', 'cuda' or 'cuda:N' (got {device!r})")
    if device.startswith("cuda"):
        from bedload.warp_runtime import cuda_available

        if not cuda_available():
            raise InputError(f"device: {device!r} asked for but Warp sees no CUDA device here (use device='cpu')")
    return device


def _check_time(name: str, value, low_open: bool = True) -> float | None:
    if value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number of seconds (got {value!r})") from None
    if not (math.isfinite(value) and (value > 0 if low_open else value >= 0) and value <= 1e7):
        raise InputError(f"{name}: must be in {'(' if low_open else '['}0, 1e7] s (got {value!r})")
    return value


class CoupledSimulation:
    """A coupled DEM-fluid (Euler-Lagrange) run of a case with the standard operations scheduled (time
    series, steady-state detection, profile sampling, health check, checkpoints, log), to which you add
    your own operations on a trigger, as in HOOMD-blue::

        sim = bedload.CoupledSimulation(case)                 # deposits the bed, spins up the fluid
        sim.add(lambda s: print(s.time), every=0.5)           # a function of the simulation, every 0.5 s
        profiles, timeseries = sim.run()                      # to the end of the averaging

    ``case``: a Case, a case-file path or a dict (None to resume ``out``). ``out``: the run directory
    (what ``bedload run --out`` writes: case.toml, log.txt, checkpoint.npz, timeseries.nc, profiles.nc);
    None runs in a temporary directory, removed with the object, and writes no checkpoints.
    ``device``: "cpu", "cuda" or "cuda:N". ``duration``: averaging duration after steady state (s),
    overrides numerics.averaging_duration. ``resume``: continue the run in ``out`` from its checkpoint.
    ``progress``: "auto" (a bar on stderr when it is a terminal, not in a notebook), True, False, or a
    callable ``f(t, t_end, qs_star, theta, phase)`` called every 0.1 s of simulated time. ``log``: None or
    False (the lines go to ``out/log.txt`` only), True (also to stderr) or a callable taking one line.

    Operations fire after each fluid period whose number k (``sim.period``) their trigger accepts, in the
    order they were added, after the standard ones; ``act(sim)`` receives this object. What they may read:
    :attr:`time`, :attr:`period`, :attr:`phase`, :attr:`case`, :meth:`particles`, :meth:`fluid`,
    :meth:`slices`, :attr:`series`. Their own state is not checkpointed.
    """

    def __init__(self, case: CaseLike | None = None, out: str | os.PathLike | None = None, *, device: str = "cpu",
                 duration: float | None = None, resume: bool = False, progress: ProgressLike = "auto",
                 log: LogLike = None):
        _check_progress(progress)
        _check_log(log)
        duration = _check_time("duration", duration)
        if resume and out is None:
            raise InputError("resume: give the run directory to resume (out=...)")
        if case is None and not resume:
            raise InputError("case: a case is needed (a Case, a case-file path or a dict), or resume=True")
        case_obj = None if case is None else _as_case(case)
        device = _check_device(device)
        self._tmp = None
        if out is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="bedload-run-")
            self.out = Path(self._tmp.name) / "run"
        else:
            self.out = Path(out)
        self.progress = progress
        self.log = log
        self._bar: _RunBar | None = None
        self._files: dict[str, Path] = {}
        from bedload.coupling.run import prepare

        self._sim = prepare(case_obj, self.out, device=device, resume=resume, averaging_duration=duration,
                            progress=self._on_progress, echo=self._echo if log else None)
        if self._tmp is not None:
            self._sim.checkpoint_path = None

    # --- what operations read -------------------------------------------------------------------------
    @property
    def case(self) -> Case:
        """The resolved case being run."""
        return self._sim.case

    @property
    def directory(self) -> Path | None:
        """The run directory (None for a run in a temporary directory)."""
        return None if self._tmp is not None else self.out

    @property
    def time(self) -> float:
        """Simulated coupled time (s)."""
        return float(self._sim.time)

    @property
    def period(self) -> int:
        """Completed fluid periods k (the triggers' clock)."""
        return int(self._sim.period)

    @property
    def fluid_period(self) -> float:
        """Fluid time step and coupling period dt_f (s)."""
        return float(self.case.numerics.fluid_period)

    @property
    def phase(self) -> str:
        """"spinup" (waiting for the steady state), "averaging" or "done"."""
        return self._sim.phase

    @property
    def series(self) -> dict[str, list[float]]:
        """The time series so far: time (s), qs (m2/s), qs_star (-), shields (-), one entry per period."""
        return self._sim.series

    @property
    def simulation(self):
        """The internal :class:`bedload.coupling.simulation.CoupledSimulation` (not a stable API)."""
        return self._sim

    def particles(self) -> xr.Dataset:
        """The grains now: ``position`` (m; x streamwise, y spanwise, z wall-normal from the domain bottom)
        and ``velocity`` (m/s) on (particle, component), ``radius`` (m), ``fixed`` (the rough bottom)."""
        system = self._sim.system
        pos = system.positions.numpy().astype(float)
        vel = system.velocities.numpy().astype(float)
        radii = system.radii.numpy().astype(float)
        fixed = system.fixed.numpy().astype(bool)
        comp = ("component", ["x", "y", "z"], {"long_name": "vector component (x streamwise, z wall-normal)"})
        return xr.Dataset(
            {"position": (("particle", "component"), pos, {"units": "m", "long_name": "particle centre"}),
             "velocity": (("particle", "component"), vel, {"units": "m/s", "long_name": "particle velocity"}),
             "radius": ("particle", radii, {"units": "m", "long_name": "particle radius"}),
             "fixed": ("particle", fixed, {"units": "1", "long_name": "fixed rough-bottom particle"})},
            coords={"particle": ("particle", np.arange(pos.shape[0]), {"long_name": "particle index"}),
                    "component": comp},
            attrs={"time": self.time, "time_units": "s"})

    def fluid(self) -> xr.Dataset:
        """The fluid column now: ``vx_f`` (m/s) and the ``phi`` it feels (-) on its nodes ``z`` (m)."""
        fluid = self._sim.fluid
        phi = self._sim.last.get("phi_nodes") if self._sim.last else None
        if phi is None:
            phi = getattr(self._sim, "_phi_nodes", np.zeros(fluid.z.size))
        return xr.Dataset(
            {"vx_f": ("z", np.asarray(fluid.u, dtype=float).copy(), {"units": "m/s", "long_name": "fluid velocity"}),
             "phi": ("z", np.asarray(phi, dtype=float).copy(), {"units": "1", "long_name": "solid volume "
                                                                "fraction seen by the fluid"})},
            coords={"z": ("z", np.asarray(fluid.z, dtype=float), {"units": "m", "long_name": "height above the "
                                                                   "domain bottom"})},
            attrs={"time": self.time, "time_units": "s"})

    def slices(self) -> xr.Dataset:
        """Instantaneous slice averages of the last coupling: ``phi`` (-) and the solid velocity ``vx_p``
        (m/s) on the averaging slices ``z`` (m, thickness numerics.slice_thickness d)."""
        sim = self._sim
        if not sim.last:
            sim.fluid_update()
        return xr.Dataset(
            {"phi": ("z", np.asarray(sim.last["phi"], dtype=float).copy(), {"units": "1", "long_name":
                                                                              "solid volume fraction"}),
             "vx_p": ("z", np.asarray(sim.last["vx_p"], dtype=float).copy(), {"units": "m/s", "long_name":
                                                                               "solid streamwise velocity"})},
            coords={"z": ("z", np.asarray(sim.grid.centres, dtype=float), {"units": "m", "long_name":
                                                                           "slice centre height"})},
            attrs={"time": self.time, "time_units": "s"})

    # --- scheduling and running -----------------------------------------------------------------------
    @property
    def operations(self) -> list:
        """Every scheduled operation, in firing order (yours are wrapped)."""
        return list(self._sim.operations)

    def add(self, operation, every: float | None = None, trigger: Periodic | None = None):
        """Schedule ``operation``: a :class:`Operation` (its ``act(sim)`` gets this object) or a plain
        function ``f(sim)``. When it fires: ``every`` simulated seconds (rounded to whole fluid periods, at
        least one), or ``trigger`` (a :class:`Periodic` in fluid periods), or the operation's own ``every``
        or ``trigger`` attribute; default every fluid period. Returns ``operation``."""
        if isinstance(operation, _InternalOperation):     # an internal operation: acts on the internal object
            self._sim.add(operation)
            return operation
        if not (hasattr(operation, "act") or callable(operation)):
            raise InputError(f"add: expected an Operation or a function of the simulation (got {operation!r})")
        if every is not None and trigger is not None:
            raise InputError("add: give either every (s) or trigger, not both")
        if every is None and trigger is None:
            every = getattr(operation, "every", None)
            trigger = getattr(operation, "trigger", None)
        if every is not None:
            every = _check_time("every", every)
            trigger = Periodic(periods_in(every, self.fluid_period))
        elif trigger is None:
            trigger = Periodic(1)
        elif not callable(trigger):
            raise InputError(f"trigger: expected a bedload.Periodic (got {trigger!r})")
        self._sim.add(_Adapter(operation, trigger, self))
        return operation

    def _echo(self, line: str) -> None:
        if callable(self.log):
            self.log(line)
        elif self._bar is not None:
            self._bar.print(line)
        else:
            _stderr_line(line)

    def _on_progress(self, t, t_end, qs_star, theta, phase) -> None:
        if self._bar is not None:
            self._bar.update(t, t_end, qs_star, theta, phase)
        elif callable(self.progress):
            self.progress(t, t_end, qs_star, theta, phase)

    def run(self, until: float | None = None) -> RunResult:
        """Run until the averaging is complete, or until the simulated time ``until`` (s); write the time
        series (and the profiles when complete) to the run directory and return them (:class:`RunResult`).
        Call again to continue. Raises :class:`bedload.errors.SimulationError` on NaN or excessive overlap
        (the state is saved to failed_checkpoint.npz first when the run has a directory)."""
        from bedload.coupling.run import finish

        until = _check_time("until", until, low_open=False)
        want_bar = self.progress is True or (self.progress == "auto" and _interactive_terminal())
        bar = _RunBar() if want_bar else None
        try:
            if bar is not None:
                bar.__enter__()
                self._bar = bar
            try:
                self._sim.run(until=until)
            finally:
                self._files = finish(self._sim, self.out)
        finally:
            self._bar = None
            if bar is not None:
                bar.__exit__(None, None, None)
        return self.results()

    @property
    def files(self) -> dict[str, Path]:
        """The files of the run directory (case, log, checkpoint, timeseries, profiles: those that exist)."""
        names = {"case": "case.toml", "log": "log.txt", "checkpoint": "checkpoint.npz",
                 "timeseries": "timeseries.nc", "profiles": "profiles.nc"}
        found = {k: self.out / v for k, v in names.items() if (self.out / v).is_file()}
        if (self.out / "vtk").is_dir():
            found["vtk"] = self.out / "vtk"
        return found

    def results(self) -> RunResult:
        """(profiles, timeseries) as written by the last :meth:`run` (profiles None until complete)."""
        from bedload.coupling.outputs import timeseries_dataset

        path = self.out / "timeseries.nc"
        timeseries = xr.load_dataset(path, engine="h5netcdf") if path.is_file() else timeseries_dataset(self._sim)
        path = self.out / "profiles.nc"
        profiles = xr.load_dataset(path, engine="h5netcdf") if self.phase == "done" and path.is_file() else None
        return RunResult(profiles, timeseries)

    def close(self) -> None:
        """Remove the temporary run directory (a run with ``out=None``); results already returned stay valid.
        Also done when the object is garbage-collected, or at the end of a ``with`` block."""
        if self._tmp is not None:
            self._tmp.cleanup()

    def __enter__(self) -> "CoupledSimulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = "temporary directory" if self._tmp is not None else str(self.out)
        return (f"<bedload.CoupledSimulation {self.case.name!r}: {self._sim.system.n} particles, t = {self.time:.2f} s, "
                f"phase {self.phase}, {len(self._sim.operations)} operations, {where}>")


def run(case: CaseLike | None, out: str | os.PathLike | None = None, device: str = "cpu", duration: float | None = None,
        *, until: float | None = None, resume: bool = False, progress: ProgressLike = "auto",
        log: LogLike = None) -> RunResult:
    """Run the coupled DEM-fluid simulation of ``case`` (bed deposition, fluid spin-up, coupled run to the
    steady state, time averaging) and return ``(profiles, timeseries)`` as xarray Datasets with units.

    Same as ``bedload run CASE --out OUT``; the arguments are those of :class:`CoupledSimulation`
    (``out=None``: a temporary directory, nothing kept on disk; ``duration``: averaging duration in s;
    ``until``: stop at this simulated time in s, profiles None if the averaging is not complete).
    """
    with CoupledSimulation(case, out, device=device, duration=duration, resume=resume, progress=progress,
                           log=log) as sim:
        return sim.run(until=until)


# --------------------------------------------------------------------------------------------------------
# rheology
# --------------------------------------------------------------------------------------------------------

def _profiles_of(item, what: str = "analyze") -> xr.Dataset | Path:
    """A run directory (Path), or a profiles / analysis Dataset, from what a user may hand in."""
    incomplete = f"{what}: the run is not complete (no time-averaged profiles); run it to the end"
    if isinstance(item, RunResult) or (isinstance(item, tuple) and len(item) == 2
                                       and all(isinstance(x, (xr.Dataset, type(None))) for x in item)):
        if item[0] is None:
            raise InputError(incomplete)
        return item[0]
    if isinstance(item, CoupledSimulation):
        if item.phase != "done":
            raise InputError(incomplete)
        return item.results().profiles
    if isinstance(item, xr.Dataset):
        return item
    if isinstance(item, (str, os.PathLike)):
        return Path(item)
    raise InputError(f"{what}: expected a run directory, a profiles Dataset or the result of bedload.run "
                     f"(got {type(item).__name__})")


def analyze(run_or_dataset, *, write: bool = False, phi_min: float | None = None,
            shear_window: float | None = None) -> xr.Dataset:
    """The rheology of a coupled run: tau_p, p_p (Pa), mu, shear_rate (1/s), I_dry, I_turb, I_visc, St, r
    (-) with standard errors, and the mixture momentum balance (momentum_* in Pa), on ``z`` (m).

    ``run_or_dataset``: a run directory, the :class:`RunResult` of :func:`run` (or its profiles Dataset),
    or a :class:`CoupledSimulation` that has finished. ``write``: for a run directory, also write
    RUN/analysis.nc and the figures in RUN/figures/ (what ``bedload analyze RUN`` does). ``phi_min``
    (default 0.05): slices with less solid carry NaN rheology; ``shear_window`` (d, default 1/3): width of
    the shear-rate fit. Formulas: docs/rheology.md.
    """
    from bedload.rheology import analysis as an

    options = {}
    if phi_min is not None:
        options["phi_min"] = phi_min
    if shear_window is not None:
        options["shear_window"] = shear_window
    item = _profiles_of(run_or_dataset)
    if isinstance(item, Path):
        if write:
            an.write_analysis(item, **options)
            with xr.open_dataset(item / "analysis.nc", engine="h5netcdf") as ds:
                return ds.load()
        return an.analyze_run(item, **options)
    if write:
        raise InputError("analyze: write=True needs a run directory (the analysis is written into it)")
    return an.analyze_profiles(item, **options)


def fit(runs: Iterable, range: tuple[float, float] | str = (1e-2, 3.0), inertial: str = "dry",  # noqa: A002
        phi_max: float | None = None, *, out: str | os.PathLike | None = None, n_bootstrap: int = 1000,
        seed: int = 0) -> dict:
    """Fit mu(I) = mu_s + (mu_2 - mu_s)/(1 + I0/I) and phi(I) = phi_max/(1 + b I) on the pooled rheology
    points of several runs (each slice with I in ``range`` is a point), with 95 % block-bootstrap intervals.

    ``runs``: run directories, :class:`RunResult`s, profiles or analysis Datasets (one or a list).
    ``range``: (low, high) of the inertial number or "LOW:HIGH"; ``inertial``: "dry" or "turb";
    ``phi_max``: fixed value (default: fitted); ``n_bootstrap`` resamples drawn with ``seed``.
    ``out``: a .json file to write with the figures next to it (what ``bedload fit RUN... --out`` does).
    Returns a dict: mu_s, mu_2, I0, phi_max, b (all -) and NAME_ci ([low, high]), n_points, n_runs, rms_mu,
    rms_phi, collapse, better_collapse (see docs/rheology.md), and ``files`` when ``out`` is given.
    """
    from bedload.rheology import fit as rf
    from bedload.rheology.analysis import analyze_profiles
    from bedload.rheology.commands import fit_command, parse_range

    if isinstance(runs, (str, os.PathLike, xr.Dataset, RunResult)):
        runs = [runs]
    runs = list(runs)
    if not runs:
        raise InputError("fit: give at least one run")
    if isinstance(range, str):
        range = parse_range(range)
    items = [_profiles_of(r, "fit") for r in runs]
    if out is not None and all(isinstance(i, Path) for i in items):
        return fit_command(items, Path(out), range, inertial, phi_max, n_bootstrap, seed)
    rf._check_options(range, inertial, phi_max, n_bootstrap)
    if out is not None and Path(out).suffix.lower() != ".json":
        raise InputError(f"out: must name a .json file, got {str(out)!r}")
    analyses, names = [], []
    for k, item in enumerate(items):
        if isinstance(item, Path):
            from bedload.rheology.analysis import analyze_run

            ds = analyze_run(item)
        else:
            ds = item if "I_dry" in item else analyze_profiles(item)
        analyses.append(ds)
        names.append(str(ds.attrs.get("case_name", f"run{k}")))
    points = rf.points_from_analyses(analyses, names=names)
    result = rf.fit_points(points, range, inertial, phi_max, n_bootstrap, seed)
    if out is not None:
        from bedload.plots.rheology import plot_fit

        out = Path(out)
        files = {"fit": rf.write_fit(result, out)}
        files.update(plot_fit(points, result, out.with_suffix("")))
        result["files"] = {k: str(v) for k, v in files.items()}
    return result


# --------------------------------------------------------------------------------------------------------
# campaigns
# --------------------------------------------------------------------------------------------------------

SUMMARY_UNITS = {
    "s_minus_one": ("1", "density ratio minus one rho_p/rho_f - 1"),
    "diameter_mm": ("mm", "particle diameter"),
    "restitution": ("1", "normal restitution coefficient"),
    "friction": ("1", "contact friction coefficient"),
    "seed": ("1", "random seed"),
    "slope": ("rad", "channel slope"),
    "cell_length": ("1", "cell length in particle diameters"),
    "cell_width": ("1", "cell width in particle diameters"),
    "mobile_layers": ("1", "mobile layers"),
    "averaging_duration_set": ("s", "averaging duration asked for"),
    "averaging_duration": ("s", "averaging duration done"),
    "shields_target": ("1", "target Shields number"),
    "shields": ("1", "Shields number max(R_xz) / ((rho_p - rho_f) g d)"),
    "shields_stderr": ("1", "standard error of shields"),
    "qs_star": ("1", "Einstein number Qs / (d sqrt((rho_p/rho_f - 1) g d))"),
    "qs_star_stderr": ("1", "standard error of qs_star"),
    "qs": ("m2/s", "volumetric transport rate per unit width"),
    "qs_stderr": ("m2/s", "standard error of qs"),
    "water_depth_d": ("1", "water depth above the nominal bed top in particle diameters"),
    "ee_shields": ("1", "Shields number predicted by the Euler-Euler model"),
    "ee_qs_star": ("1", "Einstein number predicted by the Euler-Euler model"),
    "steady_state_reached": ("1", "1 if the steady state was detected before averaging"),
    "particles": ("1", "particles in the run"),
    "particle_steps": ("1", "particle time steps computed"),
    "simulated_time_s": ("s", "simulated time"),
    "wall_time_s": ("s", "wall time of the run"),
    "sim_wall_time_s": ("s", "wall time of the coupled loop"),
    "wall_seconds_per_simulated_second": ("1", "wall seconds per simulated second"),
}


def summary_dataset(summary) -> xr.Dataset:
    """A campaign summary (:class:`bedload.campaign.CampaignSummary`) as a Dataset with dimension ``run``."""
    names = [str(r["name"]) for r in summary.rows]
    data = {}
    for column in summary.columns:
        if column == "name":
            continue
        values = [r.get(column) for r in summary.rows]
        empty = [v is None or (isinstance(v, str) and v == "") for v in values]
        numeric = all(e or isinstance(v, (int, float, np.integer, np.floating)) for e, v in zip(empty, values))
        if numeric and (column in SUMMARY_UNITS or not all(empty)):
            array = np.array([np.nan if v in (None, "") else float(v) for v in values])
            units, long_name = SUMMARY_UNITS.get(column, ("1", column.replace("_", " ")))
        else:
            array = np.array(["" if v is None else str(v) for v in values])
            units, long_name = "", column.replace("_", " ")
        attrs = {"long_name": long_name}
        if units:
            attrs["units"] = units
        data[column] = ("run", array, attrs)
    return xr.Dataset(data, coords={"run": ("run", names, {"long_name": "run name"})},
                      attrs={"summary": str(summary.path), "done": summary.done, "failed": summary.failed,
                             "pending": summary.pending, "wall_time_s": float(summary.wall_time_s)})


def run_campaign(campaign: dict | str | os.PathLike, out: str | os.PathLike, *, workers: int | None = None,
                 scheduler=None, device: str | None = None,
                 progress: Callable[[int, int, dict], None] | None = None, log: LogLike = None) -> xr.Dataset:
    """Run a campaign of coupled runs in parallel on Dask (what ``bedload campaign`` does) and return its
    summary: one entry per run on dimension ``run`` (status, shields, qs_star with stderr, water_depth_d,
    wall times, ...; numbers with units). Finished runs are not run again; running again resumes.

    ``campaign``: a campaign file (docs/campaigns.md) or a dict with the same tables (written to
    OUT/campaign.toml first; a relative ``base`` path is taken from the working directory).
    ``workers``: local worker processes (default one per core); ``scheduler``: address of a running Dask
    scheduler, a ``distributed.Client`` or a Cluster; ``device``: "cpu" or "cuda" (default the campaign's).
    ``progress(done, total, row)`` after each finished run; ``log``: True or a callable for one line per run.
    """
    from bedload.campaign.commands import campaign_command
    from bedload.campaign.runner import _check_directory
    from bedload.campaign.spec import parse_campaign

    _check_log(log)
    out = Path(out)
    if isinstance(campaign, dict):
        import copy

        import tomli_w

        data = copy.deepcopy(campaign)
        base = data.get("base")
        if isinstance(base, str) and not Path(base).is_absolute():
            data["base"] = str(Path(base).resolve())
        parsed = parse_campaign(data, source="campaign", root=Path.cwd())   # InputError before writing
        if out.exists() and not out.is_dir():
            raise InputError(f"out: {out} exists and is not a directory")
        _check_directory(parsed, out)
        from bedload.io.atomic import write_text

        try:
            text = tomli_w.dumps(data)
        except (TypeError, ValueError) as error:
            raise InputError(f"campaign: cannot be written as TOML ({error})") from None
        path = out / "campaign.toml"
        out.mkdir(parents=True, exist_ok=True)
        write_text(path, text)
        campaign = path
    echo = None if not log else (log if callable(log) else _stderr_line)
    summary = campaign_command(Path(campaign), out, scheduler=scheduler, workers=workers, device=device,
                               progress=progress, echo=echo)
    return summary_dataset(summary)


# --------------------------------------------------------------------------------------------------------
# the Euler-Euler model (exported as bedload.twophase.solve)
# --------------------------------------------------------------------------------------------------------

def twophase_solve(case: CaseLike, shields: float | None = None, **options) -> xr.Dataset:
    """One steady uniform Euler-Euler (mu(I) two-phase) solution of ``case`` as a Dataset.

    ``shields``: a target Shields number in (0, 5]: the water depth is chosen so that the solution has it
    (within 0.5 %); None solves at the case's water depth. ``options`` go to the solver
    (:func:`bedload.twophase.model.solve`: cells, suspension (default True, the paper's model with the drift
velocity; False for bedload only), fluid, tol, ...) and, with ``shields``, to
    :func:`bedload.twophase.water_depth_for_shields` (rtol, guess). Returns the profiles phi, vx_p, vx_f
    (m/s), p_p, tau_p (Pa), mu, I_dry (-), shear_rate (1/s), reynolds_stress, viscous_stress (Pa),
    drift_velocity (m/s) on ``z`` (m from the base of the mobile bed) and the scalars qs (m2/s), qs_star,
    shields (-), water_depth (m), water_depth_d, bed_surface (m), residuals. Raises ConvergenceError.
    """
    from bedload.twophase.api import solution_dataset, water_depth_for_shields
    from bedload.twophase.model import solve

    case = _as_case(case)
    if shields is None:
        return solution_dataset(solve(case, **options), case)
    try:
        target = float(shields)
    except (TypeError, ValueError):
        raise InputError(f"shields: expected a number in (0, 5] (got {shields!r})") from None
    if not (0.0 < target <= 5.0):
        raise InputError(f"shields: must be in (0, 5] (got {shields!r})")
    depth, solution = water_depth_for_shields(case, target, **options)
    ds = solution_dataset(solution, case.with_updates(channel={"water_depth": depth}))
    ds["shields_target"] = ((), target, {"units": "1", "long_name": "target Shields number"})
    return ds
