"""The coupled (phi on the fluid grid, drift velocity) EE system of issue 12: its Jacobian and its exact
solid-volume conservation. The march to the steady state is work in progress (docs/twophase.md)."""

from __future__ import annotations

import numpy as np
import pytest

from bedload.case import case_from_dict
from bedload.twophase.coupled import NB, CoupledProblem, state_from
from bedload.twophase.model import _Problem, solve


@pytest.fixture(scope="module")
def system():
    case = case_from_dict(dict(name="r2d6s2", particles=dict(diameter=0.006, density=2500.0),
                               channel=dict(slope=0.05, cell_length=30, cell_width=30, mobile_layers=10,
                                            water_depth=6.0), numerics=dict(fluid_cells=120)))
    start = solve(case)
    prob = _Problem(case, None, True, True, 400)
    cp = CoupledProblem(prob)
    return prob, cp, state_from(prob, cp, start)


def test_coloured_jacobian_matches_column_differences(system):
    _, cp, x = system
    dt = 1e-2
    x_old = x.copy()
    x = x + 1e-3 * np.sin(np.arange(x.size))          # away from any special point
    r0 = cp.residual(x, x_old, dt)
    jac = cp.jacobian(x, x_old, dt, r0)
    for col in [3 * NB + 0, 20 * NB + 1, 40 * NB + 2, 60 * NB + 3, 80 * NB + 4, 100 * NB + 4]:
        h = 1e-7 * max(abs(x[col]), 1.0 if col % NB >= 3 else 1e-3)
        xp = x.copy()
        xp[col] += h
        fd = (cp.residual(xp, x_old, dt) - r0) / h
        jc = jac[:, col].toarray().ravel()
        assert np.max(np.abs(fd - jc)) <= 1e-4 * np.max(np.abs(fd)) + 1e-12, col


def test_wall_normal_fluxes_conserve_the_solid_volume(system):
    """The mass rows are a divergence: their sum (less the replaced last row) is the change of volume."""
    _, cp, x = system
    dt = 0.1
    x_new = x.copy()
    x_new[4:-NB:NB] += 0.01 * np.cos(np.arange(cp.n))   # move ln I on the faces
    R = cp.residual(x_new, x, dt).reshape(-1, NB)
    c_new, c_old = cp.closures(x_new), cp.closures(x)
    dvol = cp.dz * (c_new["phi_f"] - c_old["phi_f"]) / dt
    # rows 0 .. n-2 are -dz dphi/dt - (Q_{j+1} - Q_j) with Q the wall-normal solid flux at the nodes
    q = np.zeros(cp.n + 1)
    phin, k = c_new["phi"], c_new["K"]
    q[1:-1] = (1.0 - phin[1:-1]) / k[1:-1] * cp.wall_normal_force(c_new)
    np.testing.assert_allclose(-(R[:cp.n - 1, 4] + dvol[:cp.n - 1]), q[1:cp.n] - q[:cp.n - 1], rtol=1e-9,
                               atol=1e-15 * np.max(np.abs(q)))
    assert q[0] == 0.0 and q[-1] == 0.0                 # no flux through the bottom or the free surface
