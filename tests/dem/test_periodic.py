"""A grain crossing the periodic boundary keeps its contact and its tangential spring, through rebuilds."""

import numpy as np
import pytest

from bedload.dem import ParticleSystem
from dem_setup import D, params

G = 9.81


def sliding_grain(x_wall: float):
    """A grain sliding on a fixed sphere of radius 1e4 d (a wall) whose top is at x = ``x_wall``; the grain
    starts 0.05 d before it and slides 0.1 d in +x. A small skin forces a rebuild every 0.005 d or so."""
    big = 1e4 * D
    p = params(gravity=(0.0, 0.0, -G), stiffness_n=2500.0, skin=0.01 * D, step_fraction=1 / 50)
    static = p.mass * G / p.stiffness_n
    x = np.array([[x_wall, 5 * D, -big], [x_wall - 0.05 * D, 5 * D, 0.5 * D - static]])
    return ParticleSystem(p, x, [big, 0.5 * D], [True, False], velocities=[[0, 0, 0], [0.2, 0, 0]])


def test_crossing_keeps_contact_and_spring():
    crossing = sliding_grain(0.0)  # the grain starts at x = L - 0.05 d and wraps to x = 0.05 d
    inside = sliding_grain(5 * D)  # the same motion far from the boundary
    p = crossing.params
    springs, rebuilds, wrapped = [], [], False
    for _ in range(200):
        crossing.run(5)
        inside.run(5)
        state = crossing.state()
        springs.append(state["springs"][1, 0].copy())
        rebuilds.append(crossing.rebuilds)
        x = state["positions"][1, 0]
        wrapped |= x < 0.5 * p.cell_x
        c = crossing.contacts()
        assert len(c.i) == 1
        n = c.branch[0] / np.linalg.norm(c.branch[0])
        f_n = -c.force[0] @ n
        f_t = np.linalg.norm(c.force[0] + f_n * n)
        assert f_t == pytest.approx(p.friction * f_n, rel=1e-9)  # sliding, at the Coulomb limit
        np.testing.assert_allclose(crossing.velocities.numpy(), inside.velocities.numpy(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(state["springs"][1, 0], inside.state()["springs"][1, 0], rtol=1e-9, atol=1e-18)
    assert wrapped, "the grain did not cross the boundary"
    assert rebuilds[-1] > 10
    norms = np.linalg.norm(springs, axis=1)
    limit = p.friction * p.mass * G / p.stiffness_t  # the spring of a grain sliding under its weight
    assert np.abs(norms / limit - 1).max() < 0.03  # (the normal force rings by 2 % after the launch)
