"""Force hooks: what they add acts for exactly one step; fixed grains ignore it."""

import numpy as np
import pytest

from bedload.dem import ParticleSystem
from bedload.warp_runtime import init_warp
from dem_setup import D, params

wp = init_warp()


@wp.kernel
def push(f: wp.array(dtype=wp.vec3d), amount: wp.vec3d):
    i = wp.tid()
    f[i] = f[i] + amount


def test_hook_force_accelerates_mobile_grains_only():
    p = params()
    x = np.array([[2 * D, 2 * D, 2 * D], [6 * D, 6 * D, 2 * D]])
    system = ParticleSystem(p, x, 0.5 * D, [False, True])
    force = np.array([1e-6, -2e-6, 3e-6])

    def hook(s):
        wp.launch(push, dim=s.n, inputs=[s.external_force, wp.vec3d(*force)], device=s.device)

    system.add_force_hook(hook)
    system.run(60)
    v = system.velocities.numpy()
    np.testing.assert_allclose(v[0], 60 * p.time_step * force / p.mass, rtol=1e-12)
    assert np.all(v[1] == 0) and np.array_equal(system.positions.numpy()[1], x[1])
    system.remove_force_hook(hook)
    system.run(10)
    np.testing.assert_allclose(system.velocities.numpy()[0], v[0], rtol=1e-15)


def test_step_counter_and_diagnostics():
    p = params()
    system = ParticleSystem(p, [[2 * D, 2 * D, 2 * D]], 0.5 * D, [False], velocities=[[0.1, 0, 0]])
    system.run(7)
    assert system.step == 7
    assert system.kinetic_energy() == pytest.approx(0.5 * p.mass * 0.01, rel=1e-12)
    assert system.max_overlap() == 0.0 and not system.has_nan()
