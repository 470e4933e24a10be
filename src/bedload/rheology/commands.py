"""The functions behind ``bedload analyze RUN`` and ``bedload fit RUN... --out FIT.json``.

Both validate their input and raise :class:`bedload.errors.InputError` with a one-line message (the CLI
prints it and exits with status 2); outputs are written atomically.
"""

from __future__ import annotations

import math
from pathlib import Path

from bedload.errors import InputError

from .analysis import _check_run_dir, write_analysis
from .fit import DEFAULT_RANGE, _check_options, collect_points, fit_points, write_fit

__all__ = ["analyze_command", "fit_command", "parse_range"]


def parse_range(text: str) -> tuple[float, float]:
    """'LOW:HIGH' -> (LOW, HIGH) with 0 < LOW < HIGH (InputError otherwise)."""
    parts = str(text).split(":")
    if len(parts) != 2:
        raise InputError(f"--range must be LOW:HIGH (e.g. 1e-2:3), got {text!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"--range must be two numbers LOW:HIGH (e.g. 1e-2:3), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise InputError(f"--range must satisfy 0 < LOW < HIGH, got {text!r}")
    return lo, hi


def analyze_command(run_dir: Path) -> dict[str, Path]:
    """Write ``RUN/analysis.nc`` and the figures in ``RUN/figures/``; returns {label: path}."""
    return write_analysis(run_dir)


def fit_command(run_dirs: list[Path], out: Path, range_: tuple[float, float] = DEFAULT_RANGE,
                inertial: str = "dry", phi_max: float | None = None, n_bootstrap: int = 1000,
                seed: int = 0) -> dict:
    """Fit the pooled runs, write ``out`` (JSON) and the figures ``<out stem>_mu_phi.png`` and
    ``<out stem>_st_r.png`` next to it. Returns the fit dict with ``files`` ({label: path}) added."""
    if isinstance(range_, str):
        range_ = parse_range(range_)
    range_ = _check_options(range_, inertial, phi_max, n_bootstrap)
    run_dirs = [Path(r) for r in run_dirs]
    if not run_dirs:
        raise InputError("fit needs at least one run directory (RUN...)")
    for r in run_dirs:
        _check_run_dir(r)
    out = Path(out)
    if out.suffix.lower() != ".json":
        raise InputError(f"--out must name a .json file, got {str(out)!r}")
    if out.exists() and out.is_dir():
        raise InputError(f"--out {str(out)!r} is a directory; give a .json file name")
    points = collect_points(run_dirs)
    result = fit_points(points, range_, inertial, phi_max, n_bootstrap, seed)
    files = {"fit": write_fit(result, out)}
    from bedload.plots.rheology import plot_fit

    files.update(plot_fit(points, result, out.with_suffix("")))
    result["files"] = {k: str(v) for k, v in files.items()}
    return result
