"""Laws against values worked out by hand and against their limits."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bedload import laws
from bedload.laws.rheology import JOP_CLASSICAL, PAPER_BEDLOAD


def test_drag_coefficient_by_hand():
    # Re_p = 100, phi = 0.2: (0.4 + 0.244) * 0.8^-3.1 = 0.644 * 1.99771...
    assert laws.drag_coefficient(100.0, 0.2) == pytest.approx(0.644 * 0.8**-3.1, rel=1e-14)
    assert 0.8**-3.1 == pytest.approx(1.997198, rel=1e-6)  # exp(3.1 ln 1.25)
    assert laws.drag_coefficient(1e9, 0.0) == pytest.approx(0.4, rel=1e-6)


def test_drag_force_stokes_limit():
    d, rho, nu, w = 1e-4, 1000.0, 1e-6, 1e-5          # Re_p = 1e-3
    force = laws.drag_force(w, d, rho, nu)
    stokes = 3 * np.pi * rho * nu * d * w
    assert force / stokes == pytest.approx(24.4 / 24.0, rel=1e-4)  # Dallavalle's 24.4 instead of 24


def test_drag_force_vector_and_density_consistency():
    d, rho, nu, phi = 0.006, 1000.0, 1e-6, 0.3
    w = np.array([[0.3, 0.0, -0.4]])
    f = laws.drag_force(w, d, rho, nu, np.array([phi]))
    speed = 0.5
    cd = laws.drag_coefficient(speed * d / nu, phi)
    assert f[0] == pytest.approx(0.5 * rho * np.pi * d**2 / 4 * cd * speed * w[0], rel=1e-12)
    # drag density = number density x force on one sphere
    n = phi / (np.pi * d**3 / 6)
    assert laws.drag_density(phi, 0.5, d, rho, nu) == pytest.approx(n * laws.drag_force(0.5, d, rho, nu, phi))


def test_settling_velocity_balances_weight():
    d, rho_p, rho_f, nu, g = 0.006, 2500.0, 1000.0, 1e-6, 9.81
    ws = laws.settling_velocity(d, rho_p, rho_f, nu, g)
    weight = (rho_p - rho_f) * g * np.pi * d**3 / 6
    assert laws.drag_force(ws, d, rho_f, nu) == pytest.approx(weight, rel=1e-12)
    # high-Re limit: sqrt(4/3 (s-1) g d / 0.4)
    assert ws == pytest.approx(np.sqrt(4 / 3 * 1.5 * g * d / 0.4), rel=0.03)


def test_mu_of_i_limits_and_value():
    r = PAPER_BEDLOAD
    assert r.mu(0.0) == pytest.approx(0.35)
    assert r.mu(1e12) == pytest.approx(0.97, rel=1e-9)
    assert r.mu(0.69) == pytest.approx((0.35 + 0.97) / 2)  # I = I0 is half way
    assert r.inertial_from_mu(0.2) == 0.0
    assert np.isinf(r.inertial_from_mu(1.0))


@given(st.floats(1e-8, 1e3))
def test_rheology_inverse_round_trips(inertial):
    for r in (PAPER_BEDLOAD, JOP_CLASSICAL):
        assert r.inertial_from_mu(r.mu(inertial)) == pytest.approx(inertial, rel=1e-6)
    assert PAPER_BEDLOAD.inertial_from_phi(PAPER_BEDLOAD.phi(inertial)) == pytest.approx(inertial, rel=1e-6, abs=1e-12)
    small = inertial % JOP_CLASSICAL.max_inertial
    assert JOP_CLASSICAL.inertial_from_phi(JOP_CLASSICAL.phi(small)) == pytest.approx(small, rel=1e-6, abs=1e-12)


def test_phi_forms():
    assert PAPER_BEDLOAD.phi(1.0) == pytest.approx(0.61 / 1.31)
    assert JOP_CLASSICAL.phi(1.0) == pytest.approx(0.61 - 0.31)
    assert JOP_CLASSICAL.max_inertial == pytest.approx(0.61 / 0.31)
    assert JOP_CLASSICAL.phi(JOP_CLASSICAL.max_inertial) == pytest.approx(0.0, abs=1e-15)


def test_inertial_numbers_by_hand():
    gamma, d, rho_p, rho_f, nu, p = 10.0, 0.006, 2500.0, 1000.0, 1e-6, 50.0
    assert laws.inertial_dry(gamma, d, rho_p, p) == pytest.approx(10 * 0.006 * np.sqrt(50.0))
    cd = laws.hindered_turbulent_drag(0.0)
    assert cd == pytest.approx(0.44)
    assert laws.inertial_turbulent(gamma, d, rho_f, cd, p) == pytest.approx(0.06 * np.sqrt(1000 * 0.44 / 50))
    assert laws.inertial_viscous(gamma, rho_f, nu, p) == pytest.approx(1e-3 * 10 / 50)
    assert laws.stokes_number(d, rho_p, p, rho_f, nu) == pytest.approx(0.006 * np.sqrt(2500 * 50) / 1e-3)
    assert laws.density_ratio_number(rho_p, rho_f, cd) == pytest.approx(np.sqrt(2.5 / 0.44))
    # I_dry = I_turb * r and St * I_visc = I_dry^2 ... identities of the three regimes
    i_dry = laws.inertial_dry(gamma, d, rho_p, p)
    i_turb = laws.inertial_turbulent(gamma, d, rho_f, cd, p)
    assert i_dry == pytest.approx(i_turb * laws.density_ratio_number(rho_p, rho_f, cd))
    assert laws.stokes_number(d, rho_p, p, rho_f, nu) * laws.inertial_viscous(gamma, rho_f, nu, p) == pytest.approx(i_dry)


def test_transport_numbers_and_laws():
    d, rho_p, rho_f, g = 0.006, 2500.0, 1000.0, 9.81
    assert laws.shields_number(1500 * g * d * 0.3, d, rho_p, rho_f, g) == pytest.approx(0.3)
    qs = 0.2 * d * np.sqrt(1.5 * g * d)
    assert laws.einstein_number(qs, d, rho_p, rho_f, g) == pytest.approx(0.2)
    assert laws.meyer_peter_muller(0.3) == pytest.approx(8 * 0.253**1.5)
    assert laws.wong_parker(0.3) == pytest.approx(3.97 * 0.2505**1.5)
    assert laws.meyer_peter_muller(0.04) == 0.0 and laws.wong_parker(0.049) == 0.0
    z = np.linspace(0, 1, 101)
    assert laws.transport_rate(z, np.full_like(z, 0.5), z) == pytest.approx(0.25)
    assert laws.shear_velocity(0.1, 0.05, g) == pytest.approx(np.sqrt(g * 0.1 * np.sin(0.05)))
