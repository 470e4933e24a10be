"""A sphere launched sliding without spin on a fixed frictional wall: slip, then rolling at 5/7 v0.

The wall is a fixed sphere of radius 1e4 d (over the travel of 0.3 d its slope stays below 3e-5, against
mu_p = 0.4), so the test runs the engine's own sphere-sphere contact, periodicity included."""

import numpy as np
import pytest

from bedload.dem import ParticleSystem
from dem_setup import D, params

G = 9.81
MU = 0.4
V0 = 0.05


def slide():
    big = 1e4 * D
    p = params(gravity=(0.0, 0.0, -G), friction=MU, stiffness_n=2500.0, step_fraction=1 / 50)
    static = p.mass * G / p.stiffness_n
    x = np.array([[5 * D, 5 * D, -big], [5 * D, 5 * D, 0.5 * D - static]])
    system = ParticleSystem(p, x, [big, 0.5 * D], [True, False], velocities=[[0, 0, 0], [V0, 0, 0]])
    t_slip = 2 * V0 / (7 * MU * G)
    n = int(2.5 * t_slip / p.time_step)
    vx, wy, arm = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        system.run(1)
        vx[k] = system.velocities.numpy()[1, 0]
        wy[k] = system.angular_velocities.numpy()[1, 1]
        arm[k] = 0.5 * D - 0.5 * system.contacts().overlap[0]
    t = p.time_step * np.arange(1, n + 1)
    return t, vx, wy, arm, t_slip


def test_slip_to_roll_transition():
    t, vx, wy, arm, t_slip = slide()
    slip = vx - wy * arm  # velocity of the contact point of the sphere
    k = int(np.flatnonzero(slip <= 0)[0])
    t_roll = t[k - 1] + (t[k] - t[k - 1]) * slip[k - 1] / (slip[k - 1] - slip[k])
    assert t_roll == pytest.approx(t_slip, rel=0.01)
    sliding = t < 0.8 * t_slip
    deceleration = -np.polyfit(t[sliding], vx[sliding], 1)[0]
    assert deceleration == pytest.approx(MU * G, rel=0.005)
    rolling = t > 1.5 * t_slip
    assert vx[rolling].mean() == pytest.approx(5 / 7 * V0, rel=0.01)
    assert np.abs(vx[rolling] / (5 / 7 * V0) - 1).max() < 0.01
