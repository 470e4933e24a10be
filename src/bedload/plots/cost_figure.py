"""The measured cost of a campaign's runs (no paper figure): DEM throughput of each run's time loop,
particle-steps per wall second against the number of particles, from the runs' summary rows. The report
writes it as ``report/figures/costs.png``; the cost model itself is fitted on the campaign side
(:mod:`bedload.campaign.cost`) and handed to the report."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bedload.io.atomic import save_figure  # noqa: E402
from bedload.plots.runs import RunData, num  # noqa: E402


def plot_costs(runs: list[RunData], path: Path) -> Path | None:
    """Throughput against N for the runs with particles, particle_steps and sim_wall_time_s; None (and no
    file) when no run has them."""
    xs, ys, names = [], [], []
    for r in runs:
        n, ps, w = num(r.row.get("particles")), num(r.row.get("particle_steps")), num(r.row.get("sim_wall_time_s"))
        if n > 0 and ps > 0 and w > 0:
            xs.append(n)
            ys.append(ps / w)
            names.append(r.name)
    if not xs:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 4), constrained_layout=True)
    ax.plot(xs, ys, "o")
    for x, y, n in zip(xs, ys, names):
        ax.annotate(n, (x, y), fontsize=6)
    ax.set(xlabel="particles N", ylabel="particle-steps per wall second (time loop)", xscale="log")
    ax.grid(alpha=0.3)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_costs"]
