"""The tangential spring: a sphere resting on a fixed wall, its contact point set sliding without spin below
the Coulomb limit, oscillates on the spring. With the contact-point displacement u = x - r theta,
m x'' = -k_t u and I theta'' = r k_t u give u'' = -k_t (1/m + r^2/I) u = -(7/2) (k_t/m) u for a solid sphere:
omega_t = sqrt(3.5 k_t / m), and v_x = v0 (1 - (2/7)(1 - cos omega_t t)), between v0 and 3/7 v0, while the
rolling mode carries the mean. The wall is a fixed sphere of radius 1e4 d, as in test_rolling.py."""

import math

import numpy as np
import pytest

from bedload.dem import ParticleSystem
from bedload.errors import InputError
from dem_setup import D, params

G = 9.81
V0 = 1e-4      # m/s: k_t u stays far below mu_p m g


def oscillation(ratio: float):
    big = 1e4 * D
    p = params(gravity=(0.0, 0.0, -G), friction=10.0, stiffness_n=2500.0, step_fraction=1 / 200,
               tangential_stiffness_ratio=ratio)
    static = p.mass * G / p.stiffness_n
    x = np.array([[5 * D, 5 * D, -big], [5 * D, 5 * D, 0.5 * D - static]])
    system = ParticleSystem(p, x, [big, 0.5 * D], [True, False], velocities=[[0, 0, 0], [V0, 0, 0]])
    omega = math.sqrt(3.5 * p.stiffness_t / p.mass)
    n = int(2.0 * (2 * math.pi / omega) / p.time_step)
    vx = np.empty(n)
    for k in range(n):
        system.run(1)
        vx[k] = system.velocities.numpy()[1, 0]
    return p.time_step * np.arange(1, n + 1), vx, omega


@pytest.mark.parametrize("ratio", [0.5, 2 / 7, 1.0])
def test_tangential_oscillation_has_the_spring_frequency(ratio):
    t, vx, omega = oscillation(ratio)
    # the minima of v_x (3/7 v0) come at omega t = pi, 3 pi
    minima = [k for k in range(1, len(vx) - 1) if vx[k] < vx[k - 1] and vx[k] <= vx[k + 1]]
    assert len(minima) == 2
    period = t[minima[1]] - t[minima[0]]
    assert period == pytest.approx(2 * math.pi / omega, rel=0.01)
    assert vx[minima[0]] == pytest.approx(3 / 7 * V0, rel=0.02)
    assert vx.max() == pytest.approx(V0, rel=0.02)


def test_the_ratio_outside_its_range_is_refused():
    for bad in (0.0, -0.1, 1.5, True):
        with pytest.raises(InputError, match="tangential_stiffness_ratio"):
            params(tangential_stiffness_ratio=bad)
