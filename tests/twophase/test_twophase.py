"""Checks of the Euler-Euler model (bedload.twophase) against analytic limits and the paper's claims."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import xarray as xr

from bedload.case import case_from_dict
from bedload.errors import ConvergenceError
from bedload.laws.rheology import PAPER_BEDLOAD
from bedload.twophase import solve_steady  # the solver (TwoPhaseSolution); twophase.solve gives a Dataset
from bedload.twophase import sweep as sweep_any
from bedload.twophase import water_depth_for_shields as depth_any
from bedload.twophase import write_profiles, write_sweep

# this module checks the bedload-only variant (its own solver); tests/twophase/test_drift.py the paper's model
solve = functools.partial(solve_steady, suspension=False)
sweep = functools.partial(sweep_any, suspension=False)
water_depth_for_shields = functools.partial(depth_any, suspension=False)
from bedload.twophase.rheology import (
    inertial_from_regularised_friction,
    regularised_friction,
    regularised_friction_slope,
)


def r2d6s2(**channel):
    base = dict(slope=0.05, cell_length=30, cell_width=30, mobile_layers=10, water_depth=17.5)
    base.update(channel)
    return case_from_dict(dict(name="r2d6s2", particles=dict(diameter=0.006, density=2500.0),
                               channel=base))


@pytest.fixture(scope="module")
def case():
    return r2d6s2()


@pytest.fixture(scope="module")
def at_01(case):
    return water_depth_for_shields(case, 0.1)


@pytest.fixture(scope="module")
def at_03(case):
    return water_depth_for_shields(case, 0.3)


# --- the regularised law --------------------------------------------------------------------------
def test_regularised_inverse_round_trip_and_limit():
    mu = np.linspace(0.0, 0.96, 200)
    for reg in (1e-6, 1e-4):
        i = inertial_from_regularised_friction(PAPER_BEDLOAD, mu, reg)
        assert np.all(np.diff(i) > 0)
        np.testing.assert_allclose(regularised_friction(PAPER_BEDLOAD, i, reg), mu, rtol=1e-10, atol=1e-14)
    # far above I_reg the regularised law is mu(I) of bedload.laws
    i = np.geomspace(1e-2, 10, 20)
    np.testing.assert_allclose(regularised_friction(PAPER_BEDLOAD, i, 1e-6), PAPER_BEDLOAD.mu(i), rtol=1e-4)
    assert np.isinf(inertial_from_regularised_friction(PAPER_BEDLOAD, 0.97, 1e-6))
    # slope by finite differences
    i = np.geomspace(1e-7, 10, 30)
    h = 1e-6 * i
    fd = (regularised_friction(PAPER_BEDLOAD, i + h, 1e-6) - regularised_friction(PAPER_BEDLOAD, i - h, 1e-6)) / (2 * h)
    np.testing.assert_allclose(regularised_friction_slope(PAPER_BEDLOAD, i, 1e-6), fd, rtol=1e-5)


# --- dry granular limit: uniform I and Bagnold profile ----------------------------------------------
def test_dry_granular_bagnold_limit():
    tan_a = 0.5                                       # mu_s 0.35 < tan a < mu_2 0.97
    slope = math.atan(tan_a)
    case = r2d6s2(slope=slope, water_depth=5.0)
    sol = solve(case, fluid=False, cells=300)
    r = PAPER_BEDLOAD
    i_exact = r.i0 * (tan_a - r.mu_s) / (r.mu_2 - tan_a)
    phi_exact = float(r.phi(i_exact))
    zs = sol.bed_surface
    v_vol = case.derived().solid_volume_per_area
    assert zs == pytest.approx(v_vol / phi_exact, rel=1e-3)
    inside = sol.z < zs - 2 * (sol.z[1] - sol.z[0])
    np.testing.assert_allclose(sol.phi[inside][1:], phi_exact, rtol=1e-3)
    mid = inside & (sol.z > 0.1 * zs)
    np.testing.assert_allclose(sol.I_dry[mid], i_exact, rtol=1e-2)
    # Bagnold: v = (2/3) I sqrt(g cos a phi) / d [zs^1.5 - (zs - z)^1.5]
    g = 9.81
    v_exact = 2.0 / 3.0 * i_exact * math.sqrt(g * math.cos(slope) * phi_exact) / case.d * (
        zs**1.5 - np.clip(zs - sol.z, 0.0, None) ** 1.5)
    scale = v_exact[inside].max()
    assert np.max(np.abs(sol.vx_p[inside] - v_exact[inside])) / scale < 0.01
    assert sol.qs > 0 and np.all(sol.vx_f == 0)


# --- threshold ---------------------------------------------------------------------------------------
def test_transport_collapses_below_threshold(case, at_01):
    _, low = water_depth_for_shields(case, 0.015)
    assert low.shields == pytest.approx(0.015, rel=0.01)
    assert low.qs_star < 1e-3
    assert low.qs_star * 100 < at_01[1].qs_star


# --- conservation, balances, grid -------------------------------------------------------------------
def test_solid_volume_and_mixture_balance(case, at_03):
    _, sol = at_03
    volume = case.derived().solid_volume_per_area
    assert abs(np.trapezoid(sol.phi, sol.z) / volume - 1.0) < 1e-10
    assert abs(sol.solid_volume / volume - 1.0) < 1e-10
    assert sol.mixture_residual < 1e-9
    assert sol.residual < 1e-8
    # the mixture balance, checked here from the profiles on the faces
    zf = sol.z_faces
    d_rho = 2500.0 - 1000.0
    cum = np.array([np.trapezoid(np.where(sol.z >= zz, sol.phi, 0.0), sol.z) for zz in zf[::25]])
    # (trapezoid of a clipped profile is only approximate: 2 % of the bed stress)
    rhs = 9.81 * math.sin(0.05) * (1000.0 * (sol.height - zf[::25]) + d_rho * cum)
    lhs = (sol.faces["reynolds_stress"] + sol.faces["viscous_stress"] + sol.faces["tau_p"])[::25]
    assert np.max(np.abs(lhs - rhs)) < 0.02 * rhs[0]


def test_grid_convergence_at_theta_03(case, at_03):
    depth, coarse = at_03
    cells = coarse.z.size - 1
    _, fine = water_depth_for_shields(case, 0.3, cells=2 * cells, guess=depth, initial=coarse)
    assert abs(fine.qs_star / coarse.qs_star - 1.0) < 0.01


def test_regularisation_independence(case, at_01):
    depth, sol = at_01
    other = solve(case.with_updates(channel={"water_depth": depth}, rheology={"regularisation": 1e-5}))
    assert abs(other.qs_star / sol.qs_star - 1.0) < 0.02
    assert abs(other.shields / sol.shields - 1.0) < 0.01


def test_answer_does_not_depend_on_the_iteration_path(case):
    c = case.with_updates(channel={"water_depth": 9.0})
    a = solve(c, relaxation=0.3)
    b = solve(c, relaxation=0.05, anderson=0, max_iterations=8000)
    assert a.qs_star == pytest.approx(b.qs_star, rel=1e-6)
    assert a.shields == pytest.approx(b.shields, rel=1e-6)


@pytest.mark.slow          # iterates the classical rheology to its refusal: ~12 s
def test_classical_rheology_is_refused_with_the_reason(case):
    c = case.with_updates(channel={"water_depth": 9.0}, rheology={"preset": "classical"})
    with pytest.raises(ConvergenceError, match="phi_max/a"):
        solve(c)


# --- sweep and files -----------------------------------------------------------------------------------
def test_sweep_hits_targets_and_writes_files(case, tmp_path):
    targets = [0.05, 0.12, 0.3, 0.6]
    seen = []
    ds = sweep(case, targets, progress=lambda i, n, s: seen.append((i, n)))
    assert seen[-1] == (4, 4)
    np.testing.assert_allclose(ds["shields"].values, targets, rtol=0.01)
    assert np.all(np.diff(ds["qs_star"].values) > 0)
    paths = write_sweep(ds, tmp_path)
    for name in ("sweep.nc", "sweep.csv", "qs_vs_shields.png"):
        assert (tmp_path / name).stat().st_size > 0
    back = xr.open_dataset(paths["netcdf"], engine="h5netcdf")
    assert back["phi"].dims == ("case", "z")
    for name, var in back.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert "[channel]" in back.attrs["case"] and back.attrs["bedload_version"]
    back.close()
    assert not list(tmp_path.glob(".*.tmp"))


def test_profiles_file(case, at_01, tmp_path):
    _, sol = at_01
    path = write_profiles(sol, case, tmp_path)
    ds = xr.open_dataset(path, engine="h5netcdf")
    for name in ("phi", "vx_p", "vx_f", "p_p", "tau_p", "mu", "I_dry", "reynolds_stress", "viscous_stress",
                 "qs", "qs_star", "shields"):
        assert name in ds and ds[name].attrs["units"] is not None and ds[name].attrs["long_name"]
    assert ds["z"].attrs["units"] == "m"
    assert float(ds["qs_star"]) == pytest.approx(sol.qs_star)
    ds.close()
