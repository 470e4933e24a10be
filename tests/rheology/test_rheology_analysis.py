"""Derived rheology fields and the mixture momentum balance on synthetic profiles with known answers."""

import math

import numpy as np
import pytest
import xarray as xr

from bedload.errors import InputError
from bedload.rheology.analysis import PHI_MIN, analyze_profiles, analyze_run, shear_rate_profile, upper_integral, write_analysis
from bedload.rheology.commands import analyze_command
from rh_synthetic import synthetic_case, synthetic_profiles, write_run


@pytest.fixture(scope="module")
def synthetic():
    case = synthetic_case()
    ds, truth = synthetic_profiles(case, stderr=0.01)
    return case, ds, truth, analyze_profiles(ds)


def interior(truth, margin_d=0.5):
    """Slices of the dense part away from the grid ends and the top of the phi profile."""
    z = truth["z"]
    return (z > 1.5 * truth["d"]) & (z < truth["big_h"] - margin_d * truth["d"]) & (truth["phi"] >= PHI_MIN)


def test_stresses_are_the_sum_of_kinetic_and_contact_parts(synthetic):
    _, _, truth, out = synthetic
    np.testing.assert_allclose(out["tau_p"], truth["tau"], rtol=1e-12)
    np.testing.assert_allclose(out["p_p"], truth["p"], rtol=1e-12, atol=1e-12)


def test_shear_rate_is_exact_for_a_quadratic_profile(synthetic):
    _, _, truth, out = synthetic
    sel = interior(truth)
    np.testing.assert_allclose(out["shear_rate"].values[sel], truth["gamma"][sel], rtol=1e-9)
    # stderr of a least-squares slope over 2m+1 slices of equal stderr s: s / sqrt(sum (k dz)^2)
    m = int(round(0.5 * out.attrs["shear_window_diameters"] * truth["d"] / truth["dz"]))
    sxx = truth["dz"] ** 2 * np.sum(np.arange(-m, m + 1) ** 2)
    np.testing.assert_allclose(out["shear_rate_stderr"].values[sel], 0.01 / math.sqrt(sxx), rtol=1e-9)


def test_inertial_and_dimensionless_numbers_by_hand(synthetic):
    case, _, truth, out = synthetic
    sel = interior(truth)
    d, rho_p, rho_f, nu = case.d, case.particles.density, case.fluid.density, case.fluid.viscosity
    g, p, phi = truth["gamma"][sel], truth["p"][sel], truth["phi"][sel]
    c_d = 0.44 / (1 - phi) ** 3.1
    np.testing.assert_allclose(out["mu"].values[sel], truth["tau"][sel] / p, rtol=1e-12)
    np.testing.assert_allclose(out["I_dry"].values[sel], g * d * np.sqrt(rho_p / p), rtol=1e-9)
    np.testing.assert_allclose(out["I_turb"].values[sel], g * d * np.sqrt(rho_f * c_d / p), rtol=1e-9)
    np.testing.assert_allclose(out["I_visc"].values[sel], rho_f * nu * g / p, rtol=1e-9)
    np.testing.assert_allclose(out["St"].values[sel], d * np.sqrt(rho_p * p) / (rho_f * nu), rtol=1e-12)
    np.testing.assert_allclose(out["r"].values[sel], np.sqrt(rho_p / (rho_f * c_d)), rtol=1e-12)
    # first-order propagation of the stderr of phi (0.01) into r = sqrt(rho_p/(rho_f C_D))
    np.testing.assert_allclose(out["r_stderr"].values[sel], out["r"].values[sel] * 0.5 * 3.1 * 0.01 / (1 - phi), rtol=1e-9)


def test_dilute_slices_are_masked(synthetic):
    _, _, truth, out = synthetic
    dilute = truth["phi"] < PHI_MIN
    assert dilute.sum() > 10
    for name in ("mu", "shear_rate", "I_dry", "I_turb", "I_visc", "St", "r"):
        assert np.isnan(out[name].values[dilute]).all(), name
        assert np.isfinite(out[name].values[interior(truth)]).all(), name
    assert np.isfinite(out["tau_p"].values).all()  # stresses themselves are kept (the balance uses them)


def test_slices_inside_the_fixed_rough_bottom_are_masked(synthetic):
    """The overlapping fixed spheres (phi up to ~0.8) carry no rheology: mu and I are NaN below the top of
    the rough bottom (z_r + 0.6 d), and finite just above it."""
    case, _, truth, out = synthetic
    z = truth["z"]
    rough_top = case.rough_bottom_top
    below = z < rough_top
    assert below.sum() > 5
    for name in ("mu", "I_dry", "I_turb"):
        assert np.isnan(out[name].values[below]).all(), name
        assert np.isfinite(out[name].values[(z > rough_top) & interior(truth)]).all(), name


def test_upper_integral_of_a_linear_profile():
    dz, top = 0.1, 1.0
    z = (np.arange(12) + 0.5) * dz  # two slices above top
    f = 2.0 - z
    exact = np.where(z < top, (2.0 * (top - z) - 0.5 * (top**2 - z**2)), 0.0)
    got = upper_integral(z, f, dz, top)
    # slice-constant quadrature: exact for whole slices, O(f' dz^2 / 8) for the own half slice
    np.testing.assert_allclose(got, exact, atol=dz**2 / 8 + 1e-12)


def test_momentum_balance_closes_for_an_exact_profile(synthetic):
    case, _, truth, out = synthetic
    valid = truth["z"] >= case.rough_bottom_top
    np.testing.assert_allclose(out["momentum_slope_term"], truth["slope_term"], rtol=2e-5)
    rel = np.abs(out["momentum_relative_residual"].values[valid])
    assert rel.max() < 2e-5, rel.max()
    assert out.attrs["momentum_max_rel_residual_bed"] < 2e-5
    assert out.attrs["momentum_max_rel_residual_flow"] < 2e-5


@pytest.mark.parametrize("term, factor", [("reynolds_stress", 1.05), ("viscous_stress", 3.0), ("phi", 1.02)])
def test_momentum_residual_detects_a_perturbed_term(synthetic, term, factor):
    case, ds, truth, out = synthetic
    bad = ds.copy(deep=True)
    bad[term] = bad[term] * factor
    res = analyze_profiles(bad)["momentum_residual"].values
    z = truth["z"]
    if term == "phi":  # slope term grows by (factor - 1)(rho_p - rho_f) g sin(a) int phi
        integral = np.where(z < truth["big_h"], 0.6 * (truth["big_h"] - z) ** 2 / (2 * truth["big_h"]), 0.0)
        expected = -(factor - 1) * (case.particles.density - case.fluid.density) * 9.81 * math.sin(case.channel.slope) * integral
        sel = z > case.d
        np.testing.assert_allclose(res[sel], expected[sel], rtol=1e-3, atol=1e-4 * truth["slope_term"].max())
    else:
        change = res - out["momentum_residual"].values  # the unperturbed residual is quadrature error only
        np.testing.assert_allclose(change, (factor - 1) * truth[{"reynolds_stress": "rxz", "viscous_stress": "sxz"}[term]],
                                   rtol=1e-9, atol=1e-12)
    assert np.abs(res).max() > 100 * np.abs(out["momentum_residual"].values).max()


def test_write_analysis_files_attributes_and_no_temporaries(tmp_path, synthetic):
    case, ds, _, _ = synthetic
    run = write_run(tmp_path / "run", ds)
    written = analyze_command(run)
    assert written["analysis"] == run / "analysis.nc"
    for key in ("figure_profiles", "figure_momentum"):
        assert written[key].parent == run / "figures" and written[key].stat().st_size > 10_000
    with xr.open_dataset(run / "analysis.nc", engine="h5netcdf") as out:
        assert out.attrs["case"] == case.to_toml()
        assert "bedload_version" in out.attrs
        for name in ("tau_p", "p_p", "mu", "shear_rate", "I_dry", "I_turb", "I_visc", "St", "r",
                     "momentum_slope_term", "momentum_stress_sum", "momentum_residual", "momentum_relative_residual"):
            assert out[name].dims == ("z",)
            assert out[name].attrs["units"] and out[name].attrs["long_name"], name
    assert not [p for p in run.rglob(".*") if p.is_file()]  # no temporary files left
    again = analyze_run(run)
    assert float(again["mu"].max()) == pytest.approx(float(xr.open_dataset(run / "analysis.nc")["mu"].max()))


def test_bad_run_directories(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        write_analysis(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="not complete"):
        analyze_command(tmp_path / "empty")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "profiles.nc").write_text("not netcdf")
    with pytest.raises(InputError, match="cannot read"):
        analyze_run(tmp_path / "broken")
    assert not (tmp_path / "empty" / "analysis.nc").exists()


def test_shear_rate_window_validation_and_ends():
    z = np.arange(10) * 0.1 + 0.05
    g, _ = shear_rate_profile(z, 3.0 * z, window=0.5)
    np.testing.assert_allclose(g, 3.0)  # truncated windows at the ends stay exact for a line
    ds, _ = synthetic_profiles()
    with pytest.raises(InputError, match="shear_window"):
        analyze_profiles(ds, shear_window=0.0)
