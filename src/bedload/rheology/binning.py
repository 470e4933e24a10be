"""Binning of rheology points in log10 of the inertial number: the quarter-decade means of the fit audit
(:mod:`bedload.rheology.fitting`) and of the figure figFitmuI (:mod:`bedload.rheology.figures`).

A module of its own (numpy only) so that both can use it without importing each other."""

from __future__ import annotations

import math

import numpy as np

#: a bin holding fewer points gives no point
MIN_POINTS_PER_BIN = 3


def bin_points(x, mu, phi, groups, bins_per_decade: int, min_points: int = MIN_POINTS_PER_BIN) -> dict:
    """The points binned in log10 x: bins 1/``bins_per_decade`` of a decade wide with edges at whole
    multiples of it (so aligned with the decades, as in :func:`collapse_metric`); every bin holding at least
    ``min_points`` points gives one point at x = 10^(mean log10 x), mu and phi their means, and standard
    errors sd (ddof 1) / sqrt(number of distinct ``groups`` in the bin): the groups (bootstrap blocks, one
    diameter of one run) are the independent units, the slices of one block being strongly correlated
    (NaN for a bin of one point).
    Returns {"I", "mu", "phi", "mu_stderr", "phi_stderr", "n"} (arrays, bins in increasing x)."""
    x = np.asarray(x, dtype=float)
    mu = np.asarray(mu, dtype=float)
    phi = np.asarray(phi, dtype=float)
    groups = np.asarray(groups)
    key = np.floor(np.log10(x) * bins_per_decade + 1e-9).astype(int)
    out = {k: [] for k in ("I", "mu", "phi", "mu_stderr", "phi_stderr", "n")}
    for k in np.unique(key):
        sel = key == k
        n = int(sel.sum())
        if n < min_points:
            continue
        n_eff = np.unique(groups[sel]).size
        out["I"].append(10.0 ** np.mean(np.log10(x[sel])))
        out["mu"].append(mu[sel].mean())
        out["phi"].append(phi[sel].mean())
        out["mu_stderr"].append(mu[sel].std(ddof=1) / math.sqrt(n_eff) if n > 1 else float("nan"))
        out["phi_stderr"].append(phi[sel].std(ddof=1) / math.sqrt(n_eff) if n > 1 else float("nan"))
        out["n"].append(n)
    return {k: np.asarray(v, dtype=int if k == "n" else float) for k, v in out.items()}


def diameter_bins(points, inertial, lo: float, hi: float, bins_per_decade: int) -> dict:
    """{diameter (m): :func:`bin_points` of that diameter's points with ``inertial`` in [``lo``, ``hi``]}, in
    increasing diameter, for ``points`` (a :class:`bedload.rheology.fitting.RheologyPoints`: its ``runs``
    give each run's diameter) and ``inertial`` (its I_dry or I_turb). Diameters with fewer than
    :data:`MIN_POINTS_PER_BIN` points in the range are left out."""
    inertial = np.asarray(inertial, dtype=float)
    diameters = np.array([float(points.runs[k]["diameter"]) for k in points.run])
    out = {}
    for d in sorted(set(diameters.tolist())):
        sel = (diameters == d) & np.isfinite(inertial) & (inertial >= lo) & (inertial <= hi)
        if sel.sum() >= MIN_POINTS_PER_BIN:
            out[d] = bin_points(inertial[sel], points.mu[sel], points.phi[sel], points.block[sel], bins_per_decade)
    return out
