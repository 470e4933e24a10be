"""Bed generation: a rough bottom that no grain passes, and a deposited bed at a random-packing fraction."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from bedload.dem import build_bed, tilted_gravity
from bedload.dem.bed import rough_bottom, solid_fraction_profile
from dem_setup import D, params


def test_rough_bottom_leaves_no_hole(rng):
    cell = 12 * D
    bottom = rough_bottom(cell, cell, D, rng)
    probe = rng.uniform(0, cell, (20000, 2))
    tree = cKDTree(bottom[:, :2], boxsize=cell)
    distance, _ = tree.query(probe)
    assert distance.max() < 0.9 * D  # a grain (diameter d) cannot reach the plane of the centres
    assert np.all(np.abs(bottom[:, 2] - 0.5 * D) <= 0.35 * D)
    assert np.ptp(bottom[:, 2]) > 0.6 * D     # a real relief: no flat layer of centres


def test_solid_fraction_profile_is_exact_for_a_slab_of_spheres():
    x = np.array([[0.0, 0.0, 2.0 * D], [0.0, 0.0, 2.4 * D]])
    edges = np.linspace(0.0, 4.0 * D, 41)
    phi = solid_fraction_profile(x, 0.5 * D, 3 * D, 2 * D, edges)
    volume = (phi * np.diff(edges)).sum() * 3 * D * 2 * D
    assert volume == pytest.approx(2 * np.pi * D**3 / 6, rel=1e-12)


def test_deposited_bed():
    p = params(gravity=tilted_gravity(0.05), stiffness_n=2e3, cell_x=6 * D, cell_y=6 * D)
    bed = build_bed(p, 300, seed=3)
    x = bed.system.positions.numpy()
    fixed = bed.system.fixed.numpy().astype(bool)
    assert 0.54 < bed.packing_fraction < 0.64
    assert np.all(x[~fixed, 2] > 0.65 * D)  # nobody fell through the bottom (fixed centres: 0.15-0.85 d)
    layers = 300 * (np.pi / 6 * D**3) / (p.cell_x * p.cell_y * bed.packing_fraction)
    assert bed.bed_top == pytest.approx(D + layers, abs=1.0 * D)
    assert bed.system.max_overlap() < 0.01
    assert bed.system.params == p  # handed back with the tilted gravity
