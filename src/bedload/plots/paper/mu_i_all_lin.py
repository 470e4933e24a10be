"""Paper figure muIAllLin (Maurin et al. 2016): μ and φ against the dry inertial number I_dry for all the
runs of table 2; the collapse holds up to I_dry ≈ 2 (φ down to I_dry ≈ 1e-5), with a slight dependence
on the density ratio: I_dry (the free-fall regime) is the better inertial number.

Ours: μ and φ of every analysed run of the campaign against I_dry (one point per slice with φ ≥ 0.05),
with the classical law (Jop et al. 2006 μ(I), linear φ(I)); colour by density ratio s - 1, shade by the
Shields number, marker by the grain diameter, as in the paper. The report writes it as
``report/figures/mu_phi_Idry.png``."""

from __future__ import annotations

from pathlib import Path

from bedload.plots.paper._inertial import plot_mu_phi_against
from bedload.plots.runs import RunData


def plot_mu_i_all_lin(runs: list[RunData], path: Path) -> Path:
    """μ and φ against I_dry for every analysed run (``run.analysis`` set), with the classical law."""
    return plot_mu_phi_against(runs, path, "dry")


__all__ = ["plot_mu_i_all_lin"]
