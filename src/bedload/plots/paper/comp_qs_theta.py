"""Paper figure compQsTheta (Maurin et al. 2016, figure 8): the dimensionless transport rate Qs* against the
Shields number θ for s - 1 = 1.5, d = 6 mm: the EL (DEM) runs and the EE (two-phase) model against the
Meyer-Peter & Müller (1948) flume data; both models agree with the data, the EE model gives θc ≈ 0.04 and
departs slightly from EL at high θ.

Ours: the campaign's EL runs at the Shields number they reached, with ±1 standard error on θ and Qs*
(the paper's symbols: colour by s - 1, shade by θ, marker by d); the EE curves handed in (a sweep of
:func:`bedload.twophase.api.sweep` per rheology: "fitted rheology" green, "paper's rheology" purple); the
MPM 1948 data (:func:`bedload.twophase.figures.reference_data`), the MPM law and Wong & Parker (2006). The
report writes it as ``report/figures/qs_theta.png``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bedload.io.atomic import save_figure  # noqa: E402
from bedload.laws.transport import meyer_peter_muller, wong_parker  # noqa: E402
from bedload.plots.runs import RunData, num, run_style, theta_range  # noqa: E402


def plot_comp_qs_theta(runs: list[RunData], ee_curves: dict[str, Any], path: Path) -> Path:
    """Qs*(θ) of the EL ``runs`` and of the EE ``ee_curves`` ({label: sweep dataset}, label starting with
    "fitted" or "paper" for its colour) with the MPM data and laws. Writes ``path``; returns it."""
    from bedload.twophase.figures import reference_data

    fig, ax = plt.subplots(figsize=(6.5, 4.8), constrained_layout=True)
    data = reference_data()
    ax.plot(data["Shields stress"], data["dimensionless bedload flux per unit width"], "k+", label="MPM 1948 data")
    theta = np.geomspace(0.02, 1.0, 300)
    ax.plot(theta, meyer_peter_muller(theta), "r-", label="MPM 8 (θ - 0.047)^1.5")
    ax.plot(theta, wong_parker(theta), "r--", lw=0.9, label="Wong & Parker 3.97 (θ - 0.0495)^1.5")
    styles = {"fitted": ("tab:green", "-"), "paper": ("tab:purple", ":")}
    for label, ds in ee_curves.items():
        colour, ls = styles.get(label.split()[0], ("0.3", "-"))
        ok = ds["qs_star"].values > 0
        ax.plot(ds["shields"].values[ok], ds["qs_star"].values[ok], ls, color=colour, marker=".", label=f"EE, {label}")
    rng = theta_range(runs)
    for run in runs:
        marker, colour = run_style(run, rng)
        q, qe = num(run.row.get("qs_star")), num(run.row.get("qs_star_stderr"))
        th, te = run.shields, num(run.row.get("shields_stderr"))
        if not (q > 0 and th > 0):
            continue
        ax.errorbar([th], [q], xerr=[te] if math.isfinite(te) else None, yerr=[qe] if math.isfinite(qe) else None,
                    fmt=marker, color=colour, ms=6, capsize=2, lw=0.8)
    ax.plot([], [], "o", color="tab:blue", label="EL runs (±1 stderr)")
    ax.set(xscale="log", yscale="log", xlim=(0.02, 1.0), ylim=(1e-4, 30), xlabel="Shields number θ",
           ylabel="Einstein number Qs*")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_comp_qs_theta"]
