"""Measuring the segregation law from a mixture's run (bedload.rheology.segregation: the lower edge of the
fine layer, its descent velocity, the inertial number there, the fit w / sqrt(g d_s) = A I^n) on synthetic
series whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from bedload.errors import InputError
from bedload.rheology.segregation import (descent_law_points, fine_layer_lower_edge, fit_descent_law,
                                          sliding_descent_velocity)

D_S, W0, I0, LAMBDA = 0.004, 2e-4, 0.05, 0.006


def _series():
    """A fine layer 1.5 d_s thick whose lower edge sinks at W0 from 0.05 m, phi_fine = 0.3 (1 - tanh) edges
    (level 1/2 of the 0.6 plateau exactly at the edge); the centroid sinks at W0 too."""
    z = np.linspace(0.0, 0.08, 401)
    t_profile = np.arange(0.5, 20.01, 0.5)
    t = np.arange(0.01, 20.001, 0.01)
    width = 0.0005
    rows = []
    for tk in t_profile:
        low = 0.05 - W0 * tk
        high = low + 1.5 * D_S
        fine = 0.3 * (np.tanh((z - low) / width) - np.tanh((z - high) / width))
        rows.append(np.stack([0.6 - fine, fine]))
    centroid = np.column_stack([np.full(t.size, 0.02), 0.05 + 0.75 * D_S - W0 * t])
    ts = xr.Dataset({"phi_class": (("profile_time", "size_class", "z"), np.array(rows)),
                     "centroid": (("time", "size_class"), centroid)},
                    coords={"profile_time": t_profile, "time": t, "z": z,
                            "class_diameter": ("size_class", [0.006, D_S])})
    za = np.linspace(0.0, 0.08, 801)
    analysis = xr.Dataset({"I_dry": ("z", I0 * np.exp((za - 0.05) / LAMBDA))}, coords={"z": za})
    return ts, analysis


def test_lower_edge_velocity_and_inertial_number():
    ts, analysis = _series()
    points = descent_law_points(ts, analysis, window=2.0)
    times = points["profile_time"].values
    assert times[0] == 1.0                                          # from FIT_START on
    edge = points["lower_edge"].values
    assert np.max(np.abs(edge - (0.05 - W0 * times))) < 2e-6         # slices 0.2 mm apart
    assert np.allclose(points["w_centroid"].values[1:-1], W0, rtol=1e-6)
    assert np.nanmax(np.abs(points["w_edge"].values[2:-2] / W0 - 1)) < 0.02
    expected = I0 * np.exp((edge - 0.05) / LAMBDA)
    assert np.allclose(points["inertial_edge"].values, expected, rtol=1e-3)
    assert np.allclose(points["w_star"].values[1:-1], W0 / math.sqrt(9.81 * D_S), rtol=1e-3)


def test_edge_and_velocity_helpers():
    z = np.linspace(0, 1, 11)
    assert fine_layer_lower_edge(z, np.where(z >= 0.55, 1.0, 0.0)) == pytest.approx(0.55, abs=1e-12)
    assert math.isnan(fine_layer_lower_edge(z, np.zeros(11)))
    assert math.isnan(fine_layer_lower_edge(z, np.ones(11)))        # never falls below half: no edge
    t = np.linspace(0, 10, 101)
    assert sliding_descent_velocity(t, 3.0 - 0.2 * t, [5.0], 1.0)[0] == pytest.approx(0.2, rel=1e-12)


def test_fit_descent_law_recovers_a_power_law_and_its_noise():
    rng = np.random.default_rng(5)
    inertial = np.geomspace(1e-3, 1e-1, 40)
    exact = 0.3 * inertial**0.7
    fit = fit_descent_law(inertial, exact)
    assert fit["A"] == pytest.approx(0.3, rel=1e-10) and fit["n"] == pytest.approx(0.7, rel=1e-10)
    misses = 0
    for _ in range(200):
        noisy = exact * np.exp(rng.normal(0, 0.2, inertial.size))
        f = fit_descent_law(inertial, noisy)
        misses += abs(f["n"] - 0.7) > 2 * f["n_stderr"]
    assert misses < 200 * 0.1                                         # ~5 % outside 2 sigma
    with pytest.raises(InputError, match="usable points"):
        fit_descent_law([0.1, -1.0], [0.1, 0.2])


def test_log_windows_measure_a_logarithmic_descent_evenly():
    """z_c = a - B ln t: on windows each 1.5 times longer than the last, the velocity is B / t at each
    window's geometric centre, to the 1.2 % by which the least-squares slope of ln t over a window 1.5 long
    differs from it (a window off by half its width would miss by 20 %)."""
    from bedload.rheology.segregation import log_windows

    centres, starts, ends = log_windows(1.0, 60.0, 1.5)
    assert starts[0] == 1.0 and np.allclose(ends[:-1], starts[1:]) and ends[-1] <= 60.0 < ends[-1] * 1.5
    assert np.allclose(centres, np.sqrt(starts * ends))
    ts, analysis = _series()
    t = ts["time"].values
    b = 0.002
    ts["centroid"].values[:, 1] = 0.05 - b * np.log(t)
    points = descent_law_points(ts, analysis, log_ratio=1.5)
    tc = points["profile_time"].values
    assert tc.size == 7 and np.allclose(points["window_start"].values, 1.5 ** np.arange(7))
    assert np.allclose(points["w_centroid"].values, b / tc, rtol=0.015)
    edge = points["lower_edge"].values                       # the mean of the linear edge over each window
    for k in range(tc.size):
        inside = (ts["profile_time"].values >= starts[k]) & (ts["profile_time"].values <= ends[k])
        assert edge[k] == pytest.approx(np.mean(0.05 - W0 * ts["profile_time"].values[inside]), abs=2e-6)
    with pytest.raises(InputError, match="ratio > 1"):
        log_windows(1.0, 10.0, 1.0)


def test_fit_over_runs_recovers_the_law_and_its_run_to_run_scatter():
    """Runs of w* = A_k I^n, each run's prefactor drawn about A with a 10 % log-normal spread: the pooled fit
    finds A and n, and the bootstrap over runs gives an interval of A that holds the truth about 95 % of the
    time (checked over repeated sets of runs)."""
    from bedload.rheology.segregation import fit_law_over_runs

    rng = np.random.default_rng(11)
    a_true, n_true = 0.2, 0.8
    exact = [(np.geomspace(0.01, 0.5, 6) * s, a_true * (np.geomspace(0.01, 0.5, 6) * s) ** n_true) for s in (1, 1.3, 1.7)]
    fit = fit_law_over_runs(exact, resamples=50)
    assert fit["A"] == pytest.approx(a_true, rel=1e-12) and fit["n"] == pytest.approx(n_true, rel=1e-12)
    assert fit["rms_ln_residual"] < 1e-12 and fit["runs"] == 3 and fit["points"] == 18
    fixed = fit_law_over_runs(exact, exponent=0.5, resamples=50)
    assert fixed["n"] == 0.5 and fixed["exponent_fixed"] and math.isnan(fixed["n_interval"][0])
    covered = 0
    trials = 60
    for _ in range(trials):
        runs = []
        for _k in range(10):
            i = np.geomspace(0.01, 0.5, 5) * rng.uniform(0.5, 2)
            runs.append((i, a_true * np.exp(rng.normal(0, 0.1)) * i**n_true * np.exp(rng.normal(0, 0.02, i.size))))
        f = fit_law_over_runs(runs, resamples=300, seed=int(rng.integers(1 << 30)))
        covered += f["A_interval"][0] <= a_true <= f["A_interval"][1]
    assert covered >= 0.8 * trials
    with pytest.raises(InputError, match="too few usable points"):
        fit_law_over_runs([([0.1], [-1.0])])


def test_last_depth_change_of_the_shields_control():
    """The control's record: the depth at each control step; the last step still at another depth than the
    final one is when the depth last changed (the change follows it)."""
    from bedload.rheology.segregation_runs import last_depth_change

    def series(times, depths):
        return xr.Dataset({"control_time": ("control_step", np.asarray(times, float)),
                           "control_water_depth_d": ("control_step", np.asarray(depths, float))})

    assert last_depth_change(series([3, 4, 7, 9, 10], [4.0, 4.0, 4.0, 4.215, 4.215])) == 7.0
    assert last_depth_change(series([3, 5, 8, 9], [4.0, 4.3, 4.1, 4.1])) == 5.0
    assert last_depth_change(series([3, 4], [4.0, 4.0])) == 0.0          # held from the start: no change
    assert last_depth_change(xr.Dataset()) == 0.0                        # no control at all
