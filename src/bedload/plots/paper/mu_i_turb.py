"""Paper figure figMuIturb (Maurin et al. 2016): μ and φ against the turbulent inertial number I_turb for
all the runs of table 2; they collapse for I_turb in [1e-2, 0.1] and split apart above.

Ours: μ and φ of every analysed run of the campaign against I_turb (one point per slice with φ ≥ 0.05),
with the classical law (Jop et al. 2006 μ(I), linear φ(I)); colour by density ratio s - 1, shade by the
Shields number, marker by the grain diameter, as in the paper. The report writes it as
``report/figures/mu_phi_Iturb.png``."""

from __future__ import annotations

from pathlib import Path

from bedload.plots.paper._inertial import plot_mu_phi_against
from bedload.plots.runs import RunData


def plot_mu_i_turb(runs: list[RunData], path: Path) -> Path:
    """μ and φ against I_turb for every analysed run (``run.analysis`` set), with the classical law."""
    return plot_mu_phi_against(runs, path, "turb")


__all__ = ["plot_mu_i_turb"]
