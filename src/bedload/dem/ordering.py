"""Spatial order of the grains: a Morton (Z-order) curve over the cells, and the neighbour rows carried to it.

Grains that touch should sit close together in memory, so that a contact fetches its partner from a cache
line already loaded (LAMMPS' ``atom_modify sort``, HOOMD-blue's space-filling-curve sorter do the same).
A bed rained in grain by grain, or one that has flowed for a while, loses that order. Sorting the grains
along a Morton curve of their cell coordinates restores it: interleaving the bits of (cx, cy, cz) keeps
cells that are near in all three directions near on the curve, unlike an x-fastest cell order, whose
z-neighbours lie a whole layer of cells apart.

The functions here are pure numpy. :meth:`bedload.dem.ParticleSystem.sort` applies them on the device
arrays: the grains' own arrays are gathered with the permutation, and the neighbour rows get the new
indices. A pair of mobile grains is held once, in the row of its higher index (docs/dem.md). When a sort
swaps the two indices, the pair moves to the other grain's row, and its tangential spring changes sign.
"""

from __future__ import annotations

import numpy as np

#: bits per cell coordinate in a 63-bit Morton code (2^21 cells per direction)
MORTON_BITS = 21


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """The low 21 bits of ``v`` spread out to every third bit of a uint64 (bit k to bit 3k)."""
    v = np.asarray(v, dtype=np.uint64) & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_code(cx, cy, cz) -> np.ndarray:
    """The Morton code (uint64) of integer cell coordinates in [0, 2^21): the bits of x, y and z interleaved,
    x lowest."""
    for name, c in (("cx", cx), ("cy", cy), ("cz", cz)):
        c = np.asarray(c)
        if c.size and (c.min() < 0 or c.max() >= 1 << MORTON_BITS):
            raise ValueError(f"morton_code: {name} must lie in [0, 2^{MORTON_BITS}), got [{c.min()}, {c.max()}]")
    return _spread_bits(cx) | (_spread_bits(cy) << np.uint64(1)) | (_spread_bits(cz) << np.uint64(2))


def cell_coordinates(positions: np.ndarray, inv_width, z0: float, dims) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer cell coordinates of points (m), as the cell lists bin them: periodic in x and y, clamped in z."""
    p = np.asarray(positions, dtype=np.float64)
    cx = np.mod(np.floor(p[:, 0] * inv_width[0]).astype(np.int64), dims[0])
    cy = np.mod(np.floor(p[:, 1] * inv_width[1]).astype(np.int64), dims[1])
    cz = np.clip(np.floor((p[:, 2] - z0) * inv_width[2]).astype(np.int64), 0, dims[2] - 1)
    return cx, cy, cz


def spatial_order(positions: np.ndarray, inv_width, z0: float, dims) -> np.ndarray:
    """The permutation (new slot -> old slot) that sorts the grains along the Morton curve of their cells;
    grains of one cell keep their relative order (a stable sort), so a sorted bed sorts to the identity."""
    code = morton_code(*cell_coordinates(positions, inv_width, z0, dims))
    return np.argsort(code, kind="stable")


def inverse_permutation(order: np.ndarray) -> np.ndarray:
    """``new_of_old`` such that ``new_of_old[order[k]] = k``."""
    order = np.asarray(order, dtype=np.int64)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size, dtype=np.int64)
    return inverse


def permuted_rows(order: np.ndarray, fixed: np.ndarray, counts: np.ndarray, neighbors: np.ndarray,
                  springs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The neighbour rows of the same pairs after the permutation ``order`` (new slot -> old slot).

    ``fixed`` (N,) bool, in the old order; ``counts`` (N,), ``neighbors`` (N, cap) and ``springs``
    (N, cap, 3) are the old rows: row i holds its partners j (mobile with j < i, or fixed) in ascending
    order, with the tangential spring of each pair as seen from i. Returns ``(counts, neighbors, springs)``
    in the new order, with the same rule. A mobile pair whose new indices are reversed moves to the other
    grain's row, and its spring changes sign: the spring is the tangential displacement of i relative to j.
    The slots past a row's count are zero. Raises ValueError when a row would hold more than ``cap``
    pairs.
    """
    order = np.asarray(order, dtype=np.int64)
    n, cap = neighbors.shape
    counts = np.asarray(counts, dtype=np.int64)
    fixed = np.asarray(fixed, dtype=bool)
    new_of_old = inverse_permutation(order)
    held = np.arange(cap)[None, :] < counts[:, None]
    owner_old = np.repeat(np.arange(n, dtype=np.int64), counts)
    partner_old = neighbors[held].astype(np.int64)
    spring = springs[held].astype(np.float64)
    owner, partner = new_of_old[owner_old], new_of_old[partner_old]
    swap = ~fixed[partner_old] & (partner > owner)
    owner, partner = np.where(swap, partner, owner), np.where(swap, owner, partner)
    spring = np.where(swap[:, None], -spring, spring)
    by_row = np.lexsort((partner, owner))
    owner, partner, spring = owner[by_row], partner[by_row], spring[by_row]
    new_counts = np.bincount(owner, minlength=n)
    if new_counts.size and new_counts.max() > cap:
        worst = int(np.argmax(new_counts))
        raise ValueError(f"row of grain slot {worst} would hold {int(new_counts[worst])} pairs after the sort, "
                         f"more than max_neighbors = {cap}")
    starts = np.concatenate(([0], np.cumsum(new_counts)[:-1]))
    slot = np.arange(owner.size) - starts[owner]
    out_neighbors = np.zeros((n, cap), dtype=neighbors.dtype)
    out_springs = np.zeros((n, cap, 3), dtype=springs.dtype)
    out_neighbors[owner, slot] = partner
    out_springs[owner, slot] = spring
    return new_counts.astype(counts.dtype), out_neighbors, out_springs
