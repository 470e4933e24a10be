"""Spatial sorting of the grains: the Morton curve, the rows carried to a permutation, and a sorted run that
follows the unsorted one grain by grain (by id) to round-off, with its springs and its checkpoints."""

import dataclasses

import numpy as np
import pytest

from bedload.dem import ParticleSystem, build_bed, tilted_gravity
from bedload.dem.ordering import inverse_permutation, morton_code, permuted_rows, spatial_order
from bedload.errors import InputError
from dem_setup import D, params


def bed_params(**changes):
    return params(gravity=tilted_gravity(0.45), stiffness_n=2e3, cell_x=6 * D, cell_y=6 * D, **changes)


@pytest.fixture(scope="module")
def flowing_state():
    """A deposited 250-grain bed tilted past its friction angle (0.45 rad): it shears, contacts open, close
    and slide, and grains change cells, so a sort really permutes them."""
    bed = build_bed(bed_params(), 250, seed=11)
    state = bed.system.state()
    rng = np.random.default_rng(5)          # the upper grains thrown along and up (saltation, 0.1-0.4 m/s)
    upper = (state["positions"][:, 2] > np.quantile(state["positions"][:, 2], 0.5)) & ~state["fixed"]
    state["velocities"][upper] += rng.uniform(-0.1, 0.4, (upper.sum(), 3)) * np.array([1.0, 0.5, 1.0])
    system = ParticleSystem.from_state(bed_params(), state)
    system.run(300)
    return system.state()


# --- the curve and the rows ----------------------------------------------------------------------------
def test_morton_code_interleaves_x_y_z():
    assert morton_code([1, 0, 0, 1, 2, 3], [0, 1, 0, 1, 0, 3], [0, 0, 1, 1, 0, 3]).tolist() == [1, 2, 4, 7, 8, 63]
    big = (1 << 21) - 1
    assert int(morton_code([big], [big], [big])[0]) == (1 << 63) - 1
    with pytest.raises(ValueError, match="cz must lie in"):
        morton_code([0], [0], [1 << 21])


def test_spatial_order_is_stable_and_sorts_to_itself():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, (500, 3))
    order = spatial_order(x, (8.0, 8.0, 8.0), 0.0, (8, 8, 8))
    assert np.array_equal(np.sort(order), np.arange(500))
    sorted_x = x[order]
    assert np.array_equal(spatial_order(sorted_x, (8.0, 8.0, 8.0), 0.0, (8, 8, 8)), np.arange(500))
    # one cell: the order given is kept
    same_cell = np.full((5, 3), 0.01)
    assert spatial_order(same_cell, (8.0, 8.0, 8.0), 0.0, (8, 8, 8)).tolist() == [0, 1, 2, 3, 4]


def _rows_from_pairs(n, cap, pairs, fixed):
    """Rows by the engine's rule from a dict {(a, b): spring of a relative to b}."""
    counts = np.zeros(n, dtype=np.int32)
    nb = np.zeros((n, cap), dtype=np.int32)
    springs = np.zeros((n, cap, 3))
    rows = {}
    for (a, b), s in pairs.items():
        owner, partner, spring = (a, b, s) if (fixed[b] or a > b) and not fixed[a] else (b, a, -s)
        rows.setdefault(owner, []).append((partner, spring))
    for owner, entries in rows.items():
        for k, (partner, spring) in enumerate(sorted(entries, key=lambda e: e[0])):
            nb[owner, k], springs[owner, k] = partner, spring
        counts[owner] = len(entries)
    return counts, nb, springs


def test_permuted_rows_hold_the_same_pairs_with_oriented_springs():
    rng = np.random.default_rng(2)
    n, cap = 40, 12
    fixed = np.zeros(n, dtype=bool)
    fixed[:6] = True
    pairs = {}
    while len(pairs) < 120:
        a, b = (int(v) for v in rng.integers(0, n, 2))
        if a == b or (fixed[a] and fixed[b]) or (a, b) in pairs or (b, a) in pairs:
            continue
        pairs[(a, b)] = rng.normal(size=3)
    counts, nb, springs = _rows_from_pairs(n, cap, pairs, fixed)
    order = rng.permutation(n)
    new_counts, new_nb, new_springs = permuted_rows(order, fixed, counts, nb, springs)
    new_of_old = inverse_permutation(order)
    expected = _rows_from_pairs(n, cap, {(int(new_of_old[a]), int(new_of_old[b])): s for (a, b), s in pairs.items()},
                                fixed[order])
    assert np.array_equal(new_counts, expected[0])
    assert np.array_equal(new_nb, expected[1])
    assert np.array_equal(new_springs, expected[2])
    assert new_counts.sum() == len(pairs)
    assert np.all(new_counts[fixed[order]] == 0)                 # fixed grains own no row
    # and back: the inverse permutation gives the rows of before
    back = permuted_rows(inverse_permutation(order), fixed[order], new_counts, new_nb, new_springs)
    assert np.array_equal(back[0], counts) and np.array_equal(back[1], nb) and np.array_equal(back[2], springs)


def test_a_row_that_would_overflow_is_refused():
    """Pairs 0-1, 0-2, 0-3 fill rows 1, 2, 3 with one pair each; with grain 0 last, its row would hold three."""
    fixed = np.zeros(4, dtype=bool)
    pairs = {(0, 1): np.ones(3), (0, 2): np.ones(3), (0, 3): np.ones(3)}
    counts, nb, springs = _rows_from_pairs(4, 2, pairs, fixed)
    with pytest.raises(ValueError, match="would hold 3 pairs"):
        permuted_rows(np.array([1, 2, 3, 0]), fixed, counts, nb, springs)
    assert permuted_rows(np.array([0, 1, 2, 3]), fixed, counts, nb, springs)[0].tolist() == [0, 1, 1, 1]


def test_sort_period_is_checked():
    with pytest.raises(InputError, match=r"sort_period must be an integer in \[0, 1e6\]"):
        bed_params(sort_period=-1)


# --- a sorted run against an unsorted one ----------------------------------------------------------------
def _pairs_by_id(system):
    """Touching pairs by grain ids, (low id, high id) -> the force on the low-id grain (N)."""
    c = system.contacts()
    ids = system.ids
    out = {}
    for i, j, f in zip(ids[c.i], ids[c.j], c.force):
        out[(int(i), int(j)) if i < j else (int(j), int(i))] = f if i < j else -f
    return out


def test_sorted_and_unsorted_runs_agree_per_grain_to_round_off(flowing_state):
    plain = ParticleSystem.from_state(bed_params(), flowing_state)
    sorted_ = ParticleSystem.from_state(bed_params(sort_period=1), flowing_state)
    for _ in range(20):                          # 1000 steps, a sort due at the start of every call
        plain.run(50)
        sorted_.run(50)
    assert sorted_.sorts >= 3 and not np.array_equal(sorted_.ids, np.arange(sorted_.n))
    assert plain.rebuilds >= 3
    x_plain = plain.positions.numpy()
    x_sorted = sorted_.in_id_order(sorted_.positions.numpy())
    moved = np.abs(x_plain - flowing_state["positions"])
    moved[:, 0] = np.minimum(moved[:, 0], plain.params.cell_x - moved[:, 0])
    assert np.max(moved) > 0.3 * D                                   # the bed did flow
    gap = np.abs(x_sorted - x_plain)
    gap[:, 0] = np.minimum(gap[:, 0], plain.params.cell_x - gap[:, 0])
    assert np.max(gap) < 1e-9 * D
    v_plain, v_sorted = plain.velocities.numpy(), sorted_.in_id_order(sorted_.velocities.numpy())
    assert np.max(np.abs(v_sorted - v_plain)) < 1e-8 * np.max(np.abs(v_plain))   # chaos amplifies round-off
    a, b = _pairs_by_id(plain), _pairs_by_id(sorted_)
    assert a.keys() == b.keys()
    assert len(a) > 30                          # a bed in contact (47 pairs at the end)
    # forces to what the position gap allowed above gives through the stiffness: k_n x 1e-9 d
    assert max(np.linalg.norm(a[k] - b[k]) for k in a) < plain.params.stiffness_n * 1e-9 * D


def test_the_tangential_history_survives_a_sort(flowing_state):
    system = ParticleSystem.from_state(bed_params(), flowing_state)
    system.run(100)
    before = _pairs_by_id(system)
    springs_before = system.springs.numpy()
    assert np.max(np.abs(springs_before)) > 0                        # the contacts hold tangential springs
    system.sort()
    assert not np.array_equal(system.ids, np.arange(system.n))
    after = _pairs_by_id(system)
    assert before.keys() == after.keys()
    # the force of each pair, its tangential part included, is that of before: the same springs, oriented
    for key, f in before.items():
        assert np.allclose(after[key], f, rtol=0, atol=1e-12 * np.linalg.norm(f) + 1e-18), key
    # a spring set to zero (what a lost history would give) changes the forces: the check above can fail
    lost = ParticleSystem.from_state(bed_params(), system.state())
    lost.springs.zero_()
    changed = _pairs_by_id(lost)
    assert max(np.linalg.norm(changed[k] - after[k]) for k in after) > 1e-3 * max(np.linalg.norm(f) for f in after.values())


def test_a_checkpoint_written_after_a_sort_resumes_to_the_same_bits(flowing_state):
    p = bed_params(sort_period=2)
    reference = ParticleSystem.from_state(p, flowing_state)
    for _ in range(6):
        reference.run(50)
    assert reference.sorts >= 1
    checkpoint = reference.state()
    for _ in range(8):
        reference.run(50)
    restored = ParticleSystem.from_state(p, checkpoint)
    assert np.array_equal(restored.ids, checkpoint["ids"])
    for _ in range(8):
        restored.run(50)
    assert restored.sorts > ParticleSystem.from_state(p, checkpoint).sorts    # it sorted again after resuming
    a, b = reference.state(), restored.state()
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_in_id_order_and_ids_of_a_restored_unsorted_state(flowing_state):
    system = ParticleSystem.from_state(bed_params(), {k: v for k, v in flowing_state.items() if k not in ("ids", "sorted_at")})
    assert np.array_equal(system.ids, np.arange(system.n))              # states written before sorting existed
    system.sort()
    ids = system.ids
    assert np.array_equal(system.in_id_order(ids), np.arange(system.n))
    with pytest.raises(InputError, match="ids must be a permutation"):
        ParticleSystem(bed_params(), flowing_state["positions"], flowing_state["radii"], flowing_state["fixed"],
                       ids=np.zeros(system.n, dtype=int))


def test_reorder_hooks_see_the_permutation(flowing_state):
    system = ParticleSystem.from_state(bed_params(), flowing_state)
    own = np.arange(system.n) * 10
    seen = []

    def hook(order):
        seen.append(order)
        own[:] = own[order]

    system.add_reorder_hook(hook)
    system.sort()
    assert len(seen) == 1
    assert np.array_equal(own, system.ids * 10)


def test_params_replace_keeps_sorting_optional():
    assert bed_params().sort_period == 0
    assert dataclasses.replace(bed_params(), sort_period=5).sort_period == 5


def test_a_seed_deposits_the_same_bed_whatever_the_sort_period():
    """The deposition never sorts, so a seed means one bed; the settled system keeps the sort period asked for."""
    plain = build_bed(bed_params(), 80, seed=4)
    sorting = build_bed(bed_params(sort_period=3), 80, seed=4)
    assert np.array_equal(plain.system.positions.numpy(), sorting.system.positions.numpy())
    assert sorting.system.params.sort_period == 3 and sorting.system.sorts == 0
