"""The drift-velocity (suspension) pieces of the EE model: the forward rheology and the implicit support."""

from __future__ import annotations

import numpy as np
import pytest

from bedload.case import case_from_dict
from bedload.laws.rheology import PAPER_BEDLOAD
from bedload.twophase.model import _Problem
from bedload.twophase.rheology import friction_from_volume_fraction, regularised_friction


def _case(**channel):
    base = dict(slope=0.05, cell_length=30, cell_width=30, mobile_layers=10, water_depth=17.5)
    base.update(channel)
    return case_from_dict(dict(name="r2d6s2", particles=dict(diameter=0.006, density=2500.0), channel=base))


def test_forward_friction_of_phi_matches_the_law_and_its_slope():
    phi = np.geomspace(1e-10, 0.6099, 200)
    mu, dmu = friction_from_volume_fraction(PAPER_BEDLOAD, phi, 1e-6)
    np.testing.assert_allclose(mu, regularised_friction(PAPER_BEDLOAD, PAPER_BEDLOAD.inertial_from_phi(phi), 1e-6),
                               rtol=1e-12)
    assert np.all(np.diff(mu) < 0)                   # denser -> smaller stress ratio
    assert mu[0] == pytest.approx(PAPER_BEDLOAD.mu_2, rel=1e-8)   # dilute limit: mu_2, no divergence
    assert dmu[0] == pytest.approx(-(0.97 - 0.35) * 0.69 * 0.31 / 0.61, rel=1e-5)   # dilute slope
    phi = np.geomspace(1e-3, 0.6, 100)
    dmu = friction_from_volume_fraction(PAPER_BEDLOAD, phi, 1e-6)[1]
    h = 1e-6 * phi
    fd = (friction_from_volume_fraction(PAPER_BEDLOAD, phi + h, 1e-6)[0]
          - friction_from_volume_fraction(PAPER_BEDLOAD, phi - h, 1e-6)[0]) / (2 * h)
    np.testing.assert_allclose(dmu, fd, rtol=1e-4)


def test_implicit_support_satisfies_both_relations():
    case = _case(water_depth=4.0)
    prob = _Problem(case, None, True, True, 200)
    m = prob.m
    phim = 0.61 * np.clip(m / (0.2 * m[-1]), 0.05, 1.0) ** 0.5
    knu = np.full(m.size - 1, 2.0)                      # Pa
    tau_m = 0.5 * prob.weight * m * (1.0 + 0.5 * m / m[-1])  # Pa: stress ratio 0.5 ... 0.75 without support
    phi, p = prob.suspension_target(phim, knu, tau_m)
    # wall-normal balance with the drift support, and the rheology tau = mu(I(phi)) P
    np.testing.assert_allclose(p, prob.pressure_on_solid_grid(phi, knu), rtol=1e-10, atol=1e-12)
    mu, _ = friction_from_volume_fraction(prob.rheology, phi, prob.reg)
    np.testing.assert_allclose((mu * p)[1:], tau_m[1:], rtol=1e-9)
    # with a uniform K nu_t the support telescopes: P(V) = (rho_p - rho_f) g cos a V - K nu_t (phi(V) - phi(0))
    assert p[-1] == pytest.approx(prob.weight * m[-1] - 2.0 * (phi[-1] - phi[0]), rel=1e-12)
    assert phi[-1] < phi[0]                              # larger ratio at depth -> looser there
