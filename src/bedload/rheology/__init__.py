"""bedload.rheology: rheology points of EL runs, the mixture momentum balance, mu(I)/phi(I) fits.

- :mod:`bedload.rheology.analysis`  ``RUN/analysis.nc``: tau_p, P_p, mu, shear rate, I_dry, I_turb, I_visc,
  St, r and the momentum balance of the paper's appendix (eq. mixtureXZ_INT)
- :mod:`bedload.rheology.fit`       pooled least-squares fits of mu(I) and phi(I) with bootstrap intervals
  and collapse metrics
- :mod:`bedload.rheology.commands`  the functions behind ``bedload analyze`` and ``bedload fit``

Formulas and methods: docs/rheology.md.
"""

from .analysis import PHI_MIN, SHEAR_WINDOW, analyze_profiles, analyze_run, write_analysis

__all__ = ["PHI_MIN", "SHEAR_WINDOW", "analyze_profiles", "analyze_run", "write_analysis"]
