"""Paper figure methodo (Maurin et al. 2016, figure 2): the depth profiles of the representative run
r2d6s2 (s - 1 = 1.5, d = 6 mm, θ = 0.455): solid volume fraction φ, stress ratio μ, the inertial numbers
and the stress repartition (granular, Reynolds and viscous shear stress against the slope contribution);
one run samples about five decades of I.

Ours: the same panels for the campaign's run nearest r2d6s2 (chosen by :mod:`bedload.plots.report`),
drawn by :func:`bedload.rheology.figures.plot_analysis`: ``profiles_rheology.png`` (φ, μ, I_dry and I_turb,
stress repartition against z/d) and ``momentum_balance.png`` (the stress repartition with the residual of
the mixture momentum balance, the paper's appendix), under ``report/figures/representative/``."""

from __future__ import annotations

from pathlib import Path

from bedload.rheology.figures import plot_analysis


def plot_methodo(analysis, out_dir: Path) -> dict[str, Path]:
    """The figure for one run's rheology analysis (:func:`bedload.rheology.analysis.analyze_run`).
    Returns {"figure_profiles": path, "figure_momentum": path}."""
    return plot_analysis(analysis, out_dir)


__all__ = ["plot_methodo"]
