"""Depth-profile figures."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bedload.io.atomic import save_figure  # noqa: E402


def plot_clear_water(ds, path, d):
    """Velocity (linear and log-law axes) and shear stresses of a clear-water column."""
    z = ds["z"].values
    fig, axes = plt.subplots(1, 3, figsize=(11, 4), constrained_layout=True)
    axes[0].plot(ds["vx_f"], z / d)
    axes[0].set(xlabel="u_f (m/s)", ylabel="z / d", title="velocity")
    keep = z > 0
    axes[1].semilogy(ds["vx_f"][keep], z[keep] / d)
    axes[1].set(xlabel="u_f (m/s)", ylabel="z / d", title="log-law axes")
    axes[2].plot(ds["reynolds_stress"], z / d, label="R_xz")
    axes[2].plot(ds["viscous_stress"], z / d, label="S_xz")
    axes[2].plot(ds["reynolds_stress"] + ds["viscous_stress"], z / d, "k--", label="sum")
    axes[2].set(xlabel="stress (Pa)", ylabel="z / d", title=f"theta = {float(ds['shields']):.3f}")
    axes[2].legend()
    for ax in axes:
        ax.grid(alpha=0.3)
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path

