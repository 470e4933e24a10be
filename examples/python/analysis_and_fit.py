"""Rheology of a coupled run: a short run of the demo case, its analysis (mu, I_dry, phi, the mixture
momentum balance) and a mu(I), phi(I) fit of its rheology points, plotted with the paper's fit.

    python examples/python/analysis_and_fit.py [OUT]   (default OUT = out/examples/analysis_and_fit)

Writes: run/profiles.nc, run/analysis.nc, fit.json, mu_phi_of_I.png
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import bedload  # noqa: E402
from bedload.laws.rheology import PAPER_BEDLOAD, friction_coefficient, volume_fraction_bedload  # noqa: E402

HERE = Path(__file__).resolve().parent
out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/analysis_and_fit")
out.mkdir(parents=True, exist_ok=True)

case = bedload.load_case(HERE.parent / "cases" / "demo.toml", **{
    "numerics.max_spinup_duration": 1.0,     # s: short, so the averages are noisy
    "numerics.averaging_duration": 2.0,
})
bedload.run(case, out / "run")
analysis = bedload.analyze(out / "run", write=True)     # also RUN/analysis.nc and RUN/figures/ (as the CLI)
print(f"mixture momentum balance: rms relative residual in the bed "
      f"{analysis.attrs['momentum_rms_rel_residual_bed']:.1%}")

# The slices inside the fixed rough bottom (z < z_r + 0.6 d, where the overlapping fixed spheres push phi
# above 0.74) carry contact stresses from the bottom, not the rheology of the mobile bed: leave them out.
rough_top = case.rough_bottom_level + 0.6 * case.d
mobile = analysis.sel(z=slice(rough_top, None))
fit = bedload.fit([mobile], range=(1e-2, 3.0), out=out / "fit.json", n_bootstrap=100)
for key in ("mu_s", "mu_2", "I0", "phi_max", "b"):
    low, high = fit[key + "_ci"]
    print(f"  {key:<8} {fit[key]:.3f}  [{low:.3f}, {high:.3f}]   (paper {fit['paper_bedload'][key]:.2f})")

i = np.geomspace(1e-2, 3.0, 100)
fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
axes[0].semilogx(mobile["I_dry"], mobile["mu"], ".", ms=3, label="slices of the run")
axes[0].semilogx(i, friction_coefficient(i, fit["mu_s"], fit["mu_2"], fit["I0"]), "k-", label="fit")
axes[0].semilogx(i, friction_coefficient(i, PAPER_BEDLOAD.mu_s, PAPER_BEDLOAD.mu_2, PAPER_BEDLOAD.i0), "r--",
                 label="paper")
axes[0].set(xlabel="I_dry", ylabel="mu", ylim=(0, 1.2))
axes[1].semilogx(mobile["I_dry"], mobile["phi"], ".", ms=3)
axes[1].semilogx(i, volume_fraction_bedload(i, fit["phi_max"], fit["b"]), "k-")
axes[1].semilogx(i, volume_fraction_bedload(i, PAPER_BEDLOAD.phi_max, PAPER_BEDLOAD.dilatancy), "r--")
axes[1].set(xlabel="I_dry", ylabel="phi", ylim=(0, 0.7))
axes[0].legend()
fig.savefig(out / "mu_phi_of_I.png", dpi=100)
print(f"wrote {out / 'run'}/, {out / 'fit.json'} and {out / 'mu_phi_of_I.png'}")
