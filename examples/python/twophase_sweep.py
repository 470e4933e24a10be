"""Euler-Euler (mu(I) two-phase) model, the paper's (with the drift velocity): one solution at a target
Shields number and a Qs*(theta) sweep, plotted against Meyer-Peter & Mueller and Wong & Parker, with the
bedload-only variant (suspension=False) beside it. About a minute on one core.

    python examples/python/twophase_sweep.py [OUT]     (default OUT = out/examples/twophase_sweep)

Writes: sweep.nc, profiles.nc, qs_vs_shields.png
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import bedload  # noqa: E402
from bedload.laws.transport import meyer_peter_muller, wong_parker  # noqa: E402

HERE = Path(__file__).resolve().parent
out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/twophase_sweep")
out.mkdir(parents=True, exist_ok=True)

case = bedload.load_case(HERE.parent / "cases" / "r2d6s2.toml")

# one solution: the water depth is chosen so that theta = 0.2
one = bedload.twophase.solve(case, shields=0.2)
one.to_netcdf(out / "profiles.nc", engine="h5netcdf")
print(f"theta = {float(one['shields']):.3f} at a water depth of {float(one['water_depth_d']):.2f} d: "
      f"Qs* = {float(one['qs_star']):.3f}")

# sweeps (continuation from low to high Shields numbers), with and without the drift
targets = np.geomspace(0.05, 0.3, 5)
sweep = bedload.twophase.sweep(case, targets)
sweep.to_netcdf(out / "sweep.nc", engine="h5netcdf")
bedload_only = bedload.twophase.sweep(case, targets, suspension=False)

theta = np.geomspace(0.04, 0.8, 200)
fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
ax.loglog(sweep["shields"], sweep["qs_star"], "o-", label="EE model, drift velocity (bedload.twophase.sweep)")
ax.loglog(bedload_only["shields"], bedload_only["qs_star"], "s:", label="EE model, bedload only")
ax.loglog(theta, meyer_peter_muller(theta), "r-", label="Meyer-Peter & Mueller")
ax.loglog(theta, wong_parker(theta), "b--", label="Wong & Parker")
ax.set(xlabel="Shields number θ", ylabel="Einstein number Qs*", ylim=(1e-3, 10))
ax.legend(fontsize=8)
ax.grid(True, which="both", alpha=0.3)
fig.savefig(out / "qs_vs_shields.png", dpi=100)

for t, q in zip(sweep["shields"].values, sweep["qs_star"].values):
    print(f"  theta = {t:.3f}  Qs* = {q:.4f}")
print(f"wrote {out / 'sweep.nc'}, {out / 'profiles.nc'} and {out / 'qs_vs_shields.png'}")
