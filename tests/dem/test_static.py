"""A static column of grains on a fixed grain: each contact carries the weight of the grains above it."""

import numpy as np
import pytest

from bedload.dem import ParticleSystem
from dem_setup import D, params

G = 9.81


def test_stack_contact_forces_equal_the_weight_above():
    """Five grains stacked on a fixed one (index 0), starting just touching, settle under gravity."""
    p = params(gravity=(0.0, 0.0, -G), step_fraction=1 / 20)
    n = 5
    z = 0.5 * D + D * np.arange(n + 1)
    x = np.column_stack([np.full(n + 1, 5 * D), np.full(n + 1, 5 * D), z])
    system = ParticleSystem(p, x, 0.5 * D, np.arange(n + 1) == 0)
    system.run(40000)
    c = system.contacts()
    weight = p.mass * np.array([0.0, 0.0, -G])
    assert sorted(zip(c.i, c.j)) == [(1, 0), (2, 1), (3, 2), (4, 3), (5, 4)]   # each row holds the grain below
    for i, j, f in zip(c.i, c.j, c.force):
        # force on grain i by the one below (the fixed one for i = 1): it carries the weight of grains i..n
        expected = -(n - i + 1) * weight
        np.testing.assert_allclose(f, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())
    assert system.kinetic_energy() < 1e-12 * p.mass * G * D
