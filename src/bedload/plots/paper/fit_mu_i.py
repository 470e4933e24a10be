"""Paper figure figFitmuI (Maurin et al. 2016, section 5.1): μ(I_dry) and φ(I_dry) of the realistic series
with the fitted bedload rheology (μ_s = 0.35, μ_2 = 0.97, I0 = 0.69, φ_max = 0.61 imposed, b = 0.31, on
I_dry in [1e-2, 3]) beside the classical law.

Ours: the rheology points of the campaign's analysed runs, the mean of each diameter in quarter-decade bins
with its error, the law fitted on them (:func:`bedload.rheology.fitting.fit_points`; solid), the paper's
fitted law (red dotted) and Jop et al. 2006 (dashed), the fitting range shaded,
drawn by :func:`bedload.rheology.figures.plot_fit`: ``fit_mu_phi.png`` (shown in the report) and
``fit_st_r.png``, under ``report/figures/``."""

from __future__ import annotations

from pathlib import Path

from bedload.rheology.figures import plot_fit


def plot_fit_mu_i(points, fit: dict, out_prefix: Path) -> dict[str, Path]:
    """The figure for ``points`` (a :class:`bedload.rheology.fitting.RheologyPoints`) and ``fit`` (the fit dict).
    Returns {"figure_mu_phi": path, "figure_st_r": path}."""
    return plot_fit(points, fit, out_prefix)


__all__ = ["plot_fit_mu_i"]
