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



def plot_run_profiles(ds, path, d, title=""):
    """EL time-averaged profiles: phi, velocities, fluid shear stresses and drag density against z/d,
    with the block-averaging standard errors as shaded bands."""
    z = ds["z"].values / d

    def band(ax, name, label=None, scale=1.0):
        mean = ds[name].values * scale
        err = ds[name + "_stderr"].values * scale if name + "_stderr" in ds else None
        (line,) = ax.plot(mean, z, label=label or name)
        if err is not None:
            ax.fill_betweenx(z, mean - err, mean + err, color=line.get_color(), alpha=0.25, linewidth=0)

    fig, axes = plt.subplots(1, 4, figsize=(14, 4.5), sharey=True, constrained_layout=True)
    band(axes[0], "phi")
    axes[0].set(xlabel="phi", ylabel="z / d", title="volume fraction")
    band(axes[1], "vx_p", "grains <v_x>")
    band(axes[1], "vx_f", "fluid <u_x>")
    axes[1].set(xlabel="velocity (m/s)", title="velocities")
    band(axes[2], "reynolds_stress", "R_xz")
    band(axes[2], "viscous_stress", "S_xz")
    axes[2].set(xlabel="stress (Pa)", title="fluid shear stress")
    band(axes[3], "drag_density", "n<f_x>")
    axes[3].set(xlabel="drag density (N/m3)", title="drag on the grains")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path
