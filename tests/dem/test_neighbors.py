"""Verlet rows with per-grain skins: complete at every step, never a force changed, restart bit-exact."""

import dataclasses

import numpy as np
import pytest

from bedload.dem import ParticleSystem, build_bed, tilted_gravity
from bedload.errors import InputError
from dem_setup import D, params

ADAPTIVE = dict(skin=0.05 * D, max_skin=0.6 * D, skin_horizon=150)


def bed_params(**changes):
    return params(gravity=tilted_gravity(0.3), stiffness_n=2e3, cell_x=5 * D, cell_y=5 * D, **changes)


@pytest.fixture(scope="module")
def agitated_state():
    """A deposited 120-grain bed whose upper grains are thrown up and along at up to ~0.5 m/s (up to 0.003 d
    per step): fast grains over a bed at rest, as in saltation."""
    bed = build_bed(bed_params(), 120, seed=3)
    state = bed.system.state()
    rng = np.random.default_rng(5)
    z = state["positions"][:, 2]
    upper = (z > np.quantile(z, 0.6)) & ~state["fixed"]
    kick = np.zeros_like(state["velocities"])
    kick[upper] = rng.uniform(-0.2, 0.4, (upper.sum(), 3)) * np.array([1.0, 0.5, 1.0])
    state["velocities"] = state["velocities"] + kick
    return state


def touching_pairs_brute_force(system) -> set[tuple[int, int]]:
    """Every touching pair (i < j, at least one mobile) from all N^2 distances (minimum image)."""
    x = system.positions.numpy().astype(float)
    r = system.radii.numpy().astype(float)
    fixed = system.fixed.numpy().astype(bool)
    lx, ly = system.params.cell_x, system.params.cell_y
    b = x[None, :, :] - x[:, None, :]
    b[..., 0] -= lx * np.round(b[..., 0] / lx)
    b[..., 1] -= ly * np.round(b[..., 1] / ly)
    touching = np.sum(b * b, axis=-1) < (r[:, None] + r[None, :]) ** 2
    i, j = np.nonzero(np.triu(touching, 1))
    keep = ~(fixed[i] & fixed[j])
    return set(zip(i[keep].tolist(), j[keep].tolist()))


def row_pairs(system) -> set[tuple[int, int]]:
    c = system.contacts()
    return {(min(a, b), max(a, b)) for a, b in zip(c.i.tolist(), c.j.tolist())}


def test_rows_hold_every_touching_pair(agitated_state):
    system = ParticleSystem.from_state(bed_params(**ADAPTIVE), agitated_state)
    for step in range(800):
        system.run(1)
        assert row_pairs(system) == touching_pairs_brute_force(system)
        if step % 50 == 0:  # the rows' cheap maximum overlap is the contact report's
            overlaps = system.contacts().overlap
            assert system.max_overlap() == pytest.approx(overlaps.max() / D if overlaps.size else 0.0, rel=1e-12)
    allowance = system.drift_allowance.numpy()
    assert allowance.max() > 2.0 * allowance.min()  # the skins did differ between grains


@pytest.mark.parametrize("fast_first", [False, True])
def test_a_fast_grain_is_listed_before_it_arrives(fast_first):
    """A grain at rest and one flying at it, 0.2 d apart at the build: the fast one's skin (0.6 d) covers the
    gap, the resting one's (0.05 d) does not, and no rebuild comes before they touch (the fast grain may
    drift 0.3 d). The pair must be in the rows from the first step, whichever of the two owns it."""
    p = params(**ADAPTIVE)
    speed = 0.3 * D / (p.skin_horizon * p.time_step) * 1.01  # its allowance: half the largest skin
    at_rest, flying = [5 * D, 5 * D, 5 * D], [6.2 * D, 5 * D, 5 * D]
    order = [flying, at_rest] if fast_first else [at_rest, flying]
    v = [[-speed, 0, 0], [0, 0, 0]] if fast_first else [[0, 0, 0], [-speed, 0, 0]]
    system = ParticleSystem(p, order, 0.5 * D, [False, False], velocities=v)
    builds_at_touch = None
    for _ in range(int(0.25 * D / (speed * p.time_step))):
        system.run(1)
        assert row_pairs(system) == touching_pairs_brute_force(system)
        if row_pairs(system) and builds_at_touch is None:
            builds_at_touch = system.rebuilds
    assert builds_at_touch == 1  # touching, on the rows of the first build


def test_skins_decide_no_force(agitated_state):
    """The same trajectory to the bit with one small skin, one large skin and per-grain skins; the per-grain
    skins rebuild less often than the small one while keeping its short rows for the grains at rest."""
    runs = {}
    for name, changes in {"small": dict(skin=0.05 * D), "large": dict(skin=0.6 * D), "adaptive": ADAPTIVE}.items():
        system = ParticleSystem.from_state(bed_params(**changes), agitated_state)
        system.run(1500)
        runs[name] = system
    reference = runs["small"].state()
    for name in ("large", "adaptive"):
        state = runs[name].state()
        for key in ("positions", "velocities", "angular_velocities"):
            assert np.array_equal(state[key], reference[key]), (name, key)
    assert runs["adaptive"].rebuilds < 0.8 * runs["small"].rebuilds
    entries = {name: int(s.neighbor_count.numpy().sum()) for name, s in runs.items()}
    assert entries["adaptive"] < 0.7 * entries["large"]


def test_allowance_is_the_distance_covered_in_the_horizon(agitated_state):
    p = bed_params(**ADAPTIVE)
    state = dict(agitated_state, rebuild_flag=np.ones_like(agitated_state["rebuild_flag"]))
    system = ParticleSystem.from_state(p, state)
    system.run(1)  # the build comes first in a step: it sees the state's velocities
    speed = np.linalg.norm(np.where(state["fixed"][:, None], 0.0, state["velocities"]), axis=1)
    expected = np.clip(speed * p.skin_horizon * p.time_step, 0.5 * p.skin, 0.5 * p.max_skin)
    np.testing.assert_allclose(system.drift_allowance.numpy(), expected, rtol=1e-12)
    assert (expected == 0.5 * p.max_skin).any() and (expected == 0.5 * p.skin).any()


def test_restore_with_per_grain_skins_is_bit_exact(agitated_state):
    p = bed_params(**ADAPTIVE)
    reference = ParticleSystem.from_state(p, agitated_state)
    reference.run(333)
    checkpoint = reference.state()
    reference.run(400)
    restored = ParticleSystem.from_state(p, checkpoint)
    restored.run(400)
    assert restored.rebuilds == reference.rebuilds  # the allowances came back with the rows: no extra build
    for key, value in reference.state().items():
        assert np.array_equal(value, restored.state()[key]), key
    # restored under another skin rule, the rows are rebuilt at once
    other = ParticleSystem.from_state(dataclasses.replace(p, skin_horizon=80), checkpoint)
    other.run(1)
    assert other.rebuilds == ParticleSystem.from_state(p, checkpoint).rebuilds + 1


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(skin=0.2 * D, max_skin=0.1 * D), "max_skin"),
        (dict(max_skin=2.5 * D), "max_skin"),
        (dict(skin_horizon=-1), "skin_horizon"),
        (dict(max_skin=1.0 * D), "cell_x and cell_y"),
    ],
)
def test_skin_parameters_are_checked(changes, message):
    with pytest.raises(InputError, match=message):
        bed_params(**changes)
