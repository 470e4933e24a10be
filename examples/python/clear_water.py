"""The clear-water column of the paper's case r2d6s2: velocity profile, log law and Shields number.

    python examples/python/clear_water.py [OUT]        (default OUT = out/examples/clear_water)

Writes: clear_water.nc, clear_water.png
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import bedload  # noqa: E402

HERE = Path(__file__).resolve().parent
out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/clear_water")
out.mkdir(parents=True, exist_ok=True)

case = bedload.load_case(HERE.parent / "cases" / "r2d6s2.toml")
column = bedload.clear_water(case)                       # xarray Dataset: vx_f, reynolds_stress, ... on z (m)
column.to_netcdf(out / "clear_water.nc", engine="h5netcdf")

d = case.d
z, u = column["z"].values, column["vx_f"].values
u_star = np.sqrt(9.81 * case.channel.water_depth * d * np.sin(case.channel.slope))   # depth-slope u* (m/s)
# log law of the undamped mixing length l_m = kappa z: u/u* = ln(z u*/nu)/kappa + B, B = -1.23 (docs/fluid.md)
log_law = u_star * (np.log(np.maximum(z, 1e-9) * u_star / case.fluid.viscosity) / case.fluid.kappa - 1.23)

fig, axes = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
axes[0].semilogy(u, z / d, label="bedload.clear_water")
keep = z * u_star / case.fluid.viscosity > 50                # z+ > 50
axes[0].semilogy(log_law[keep], z[keep] / d, "k--", label="log law, B = -1.23")
axes[0].set(xlabel=f"u_f ({column['vx_f'].attrs['units']})", ylabel="z / d", title="velocity")
axes[0].legend()
axes[1].plot(column["reynolds_stress"], z / d, label="R_xz")
axes[1].plot(column["viscous_stress"], z / d, label="S_xz")
axes[1].set(xlabel="stress (Pa)", title=f"Shields number {float(column['shields']):.3f}")
axes[1].legend()
fig.savefig(out / "clear_water.png", dpi=100)

layer = keep & (z < 0.1 * z[-1])
error = np.max(np.abs(u[layer] / log_law[layer] - 1.0))
print(f"surface velocity {u[-1]:.3f} m/s, Shields number {float(column['shields']):.3f}, "
      f"largest deviation from the log law in the log layer {error:.2%}")
print(f"wrote {out / 'clear_water.nc'} and {out / 'clear_water.png'}")
