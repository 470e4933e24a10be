"""Binary head-on collisions: measured restitution and contact duration against the analytic law."""

import numpy as np
import pytest

from bedload.dem import ParticleSystem, contact_duration
from dem_setup import D, params

STEP_FRACTION = 1 / 200  # the measured restitution depends on the step; see docs/dem.md for 1/10..1/50


def collide(e, fixed_target: bool):
    """Grain 0 hits grain 1 (moving head-on, or fixed); returns (restitution, duration, analytic duration)."""
    p = params(restitution=e, step_fraction=STEP_FRACTION)
    v0 = 0.1
    gap = 0.37 * v0 * p.time_step  # the contact starts inside a step, as in a real bed
    x = np.array([[5 * D, 5 * D, 5 * D], [6 * D + gap, 5 * D, 5 * D]])
    if fixed_target:
        v = np.array([[v0, 0, 0], [0, 0, 0]])
        m_eff = p.mass
    else:
        v = np.array([[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]])
        m_eff = 0.5 * p.mass
    system = ParticleSystem(p, x, 0.5 * D, [False, fixed_target], velocities=v)
    t_c = contact_duration(m_eff, p.stiffness_n, e)
    touching = 0
    for _ in range(int(3 * t_c / p.time_step)):
        system.run(1)
        touching += np.count_nonzero(np.linalg.norm(system.contacts().force, axis=1) > 0)
    u = system.velocities.numpy()[:, 0]
    restitution = (u[1] - u[0]) / v0
    return restitution, touching * p.time_step, t_c


@pytest.mark.parametrize("e", [0.5, 0.9])
@pytest.mark.parametrize("fixed_target", [False, True])
def test_restitution_and_duration(e, fixed_target):
    restitution, duration, t_c = collide(e, fixed_target)
    assert restitution == pytest.approx(e, rel=0.01)
    assert duration == pytest.approx(t_c, rel=0.02)


def test_collision_conserves_momentum_and_leaves_no_spin():
    p = params(restitution=0.5)
    x = np.array([[5 * D, 5 * D, 5 * D], [6.01 * D, 5.2 * D, 5 * D]])  # oblique, with friction
    v = np.array([[0.1, 0, 0], [-0.1, 0, 0]])
    system = ParticleSystem(p, x, 0.5 * D, [False, False], velocities=v)
    system.run(400)
    u = system.velocities.numpy()
    assert np.abs(u.sum(axis=0)).max() < 1e-15
    w = system.angular_velocities.numpy()
    assert np.abs(w[0] - w[1]).max() < 1e-12 * np.abs(w).max() + 1e-300  # equal spins from equal torques
    assert np.abs(w).max() > 0  # the oblique frictional impact did spin them
