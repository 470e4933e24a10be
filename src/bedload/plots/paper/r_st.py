"""Paper figure rSt (Maurin et al. 2016, figure 3a): the rheology points of the runs in the (St, r) plane
(Stokes number, and the ratio r of the free-fall to the turbulent time scale with C_D = 0.44 (1-φ)^-3.1)
against the regime boundaries of Courrech du Pont et al. (2003): viscous for St < 1, free-fall /
turbulent transition for r_c in [1, 6].

Ours: every slice with φ ≥ 0.05 of every analysed run of the campaign, with the paper's symbols (colour by
s - 1, shade by θ, marker by d), the band r in [1, 6] and the line St = 1. The report writes it as
``report/figures/st_r.png``."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bedload.io.atomic import save_figure  # noqa: E402
from bedload.plots.runs import RunData, run_style, scatter, theta_range  # noqa: E402


def plot_r_st(runs: list[RunData], path: Path) -> Path:
    """The (St, r) plane of the analysed runs (``run.analysis`` set). Writes ``path``; returns it."""
    fig, ax = plt.subplots(figsize=(5.8, 4.5), constrained_layout=True)
    rng = theta_range(runs)
    for run in runs:
        ds = run.analysis
        ok = np.isfinite(ds["St"].values) & np.isfinite(ds["r"].values)
        marker, colour = run_style(run, rng)
        scatter(ax, ds["St"].values[ok], ds["r"].values[ok], marker, colour, run.name)
    ax.axhspan(1.0, 6.0, color="0.9", zorder=-1, label="free-fall / turbulent transition, r_c in [1, 6]")
    ax.axvline(1.0, color="k", ls="--", lw=0.8, label="St = 1 (viscous)")
    ax.set(xscale="log", yscale="log", xlabel="St", ylabel="r (C_D = 0.44 (1-φ)^-3.1)", title="(St, r) plane")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=6)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_r_st"]
