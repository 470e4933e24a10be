"""Reproducibility on the CPU: same seed, same bits; checkpoint and restore, same bits; graphs or not."""

import numpy as np
import pytest

from bedload.dem import ParticleSystem, build_bed, tilted_gravity
from dem_setup import D, params


def bed_params():
    return params(gravity=tilted_gravity(0.3), stiffness_n=2e3, cell_x=5 * D, cell_y=5 * D)


@pytest.fixture(scope="module")
def bed():
    return build_bed(bed_params(), 120, seed=7)


def assert_same_state(a: dict, b: dict):
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_same_seed_same_bits(bed):
    again = build_bed(bed_params(), 120, seed=7)
    assert_same_state(bed.system.state(), again.system.state())
    other = build_bed(bed_params(), 120, seed=8)
    assert not np.array_equal(other.system.state()["positions"], again.system.state()["positions"])


def test_checkpoint_restore_is_bit_exact(bed):
    p = bed_params()
    reference = ParticleSystem.from_state(p, bed.system.state())
    reference.run(700)
    checkpoint = reference.state()
    reference.run(900)

    restored = ParticleSystem.from_state(p, checkpoint)
    restored.run(400)
    restored = ParticleSystem.from_state(p, restored.state())  # twice, mid-way
    restored.run(500)
    assert restored.rebuilds > ParticleSystem.from_state(p, checkpoint).rebuilds  # lists were rebuilt after restoring
    assert_same_state(reference.state(), restored.state())


def test_graph_replay_equals_eager_steps(bed):
    p = bed_params()
    graph = ParticleSystem.from_state(p, bed.system.state())
    eager = ParticleSystem.from_state(p, bed.system.state())
    graph.run(123)
    graph.run(77)
    eager.run(200, graph=False)
    assert_same_state(graph.state(), eager.state())
