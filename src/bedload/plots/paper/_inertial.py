"""The drawing shared by the paper's figures figMuIturb (:mod:`.mu_i_turb`) and muIAllLin
(:mod:`.mu_i_all_lin`): μ and φ of every analysed run against one inertial number, with the classical law."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bedload.io.atomic import save_figure  # noqa: E402
from bedload.laws.rheology import JOP_CLASSICAL  # noqa: E402
from bedload.plots.runs import CMAP_OF_S1, RunData, run_style, scatter, theta_range  # noqa: E402


def plot_mu_phi_against(runs: list[RunData], path: Path, which: str) -> Path:
    """mu and phi against I_dry (``which="dry"``) or I_turb (otherwise) for every analysed run, with the
    classical law (Jop 2006). Writes ``path``; returns it."""
    key = "I_dry" if which == "dry" else "I_turb"
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3), constrained_layout=True)
    rng = theta_range(runs)
    for run in runs:
        ds = run.analysis
        x, mu, phi = ds[key].values, ds["mu"].values, ds["phi"].values
        ok = np.isfinite(x) & (x > 0) & np.isfinite(mu)
        marker, colour = run_style(run, rng)
        label = f"{run.name} (θ={run.shields:.2f})"
        scatter(axes[0], x[ok], mu[ok], marker, colour, label)
        scatter(axes[1], x[ok], phi[ok], marker, colour, label)
    grid = np.logspace(-5, 1.5, 300)
    axes[0].plot(grid, JOP_CLASSICAL.mu(grid), "k--", label="classical: Jop 2006 (μs 0.38, μ2 0.64, I0 0.279)")
    phi_lin = JOP_CLASSICAL.phi(grid)
    axes[1].plot(grid[phi_lin > 0], phi_lin[phi_lin > 0], "k--", label="classical: 0.61 - 0.31 I")
    sub = "dry" if which == "dry" else "turb"
    for ax, ylabel in zip(axes, ["μ = τp / Pp", "φ"]):
        ax.set_xscale("log")
        ax.set(xlabel=f"$I_{{{sub}}}$", ylabel=ylabel, xlim=(1e-5, 30))
        ax.grid(alpha=0.3)
    axes[0].set_ylim(0, 1.5)
    axes[1].set_ylim(0, 0.7)
    axes[0].legend(fontsize=6, ncol=2)
    ratios = sorted({round(r.s1, 6) for r in runs if math.isfinite(r.s1)})
    handles = [matplotlib.lines.Line2D([], [], ls="", marker="s", color=matplotlib.colormaps[
        CMAP_OF_S1.get(s1, "Purples")](0.75), label=f"s - 1 = {s1:g}") for s1 in ratios]
    if handles:
        axes[1].legend(handles=handles, fontsize=7, title="colour: density ratio", title_fontsize=7)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
