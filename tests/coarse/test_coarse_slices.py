"""Sliced sphere volumes, volume fraction, solid averages and force density against analytic answers."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bedload.coarse import (
    SliceGrid,
    force_density,
    slice_volume_of_sphere,
    sliced_volumes,
    solid_average,
    sphere_volume_below,
    volume_fraction,
)

D = 0.006
R = D / 2


def test_grid_geometry():
    g = SliceGrid.from_bounds(0.0, 0.1, 0.001, 0.2, 0.3)
    assert g.n == 100
    assert g.edges[0] == 0.0 and g.edges[-1] == pytest.approx(0.1, abs=1e-15)
    assert g.slice_volume == pytest.approx(0.2 * 0.3 * 0.001, rel=1e-15)
    np.testing.assert_allclose(g.centres, 0.0005 + 0.001 * np.arange(100), rtol=0, atol=1e-16)
    g2 = SliceGrid.from_bounds(0.0, 0.1005, 0.001, 1.0, 1.0)
    assert g2.n == 101 and g2.top >= 0.1005
    with pytest.raises(ValueError):
        SliceGrid(0.0, -1.0, 3, 1.0, 1.0)


def test_cap_formula_and_limits():
    zc, r = 0.3, 0.1
    full = 4 / 3 * np.pi * r**3
    assert sphere_volume_below(zc - r - 1e-3, zc, r) == 0.0
    assert sphere_volume_below(zc - r, zc, r) == 0.0
    assert sphere_volume_below(zc + r, zc, r) == pytest.approx(full, rel=1e-15)
    assert sphere_volume_below(zc + 5 * r, zc, r) == pytest.approx(full, rel=1e-15)
    assert sphere_volume_below(zc, zc, r) == pytest.approx(full / 2, rel=1e-15)
    h = np.linspace(0, 2 * r, 101)
    cap = np.pi * h**2 * (3 * r - h) / 3
    np.testing.assert_allclose(sphere_volume_below(zc - r + h, zc, r), cap, rtol=1e-13, atol=1e-18)
    # small caps: V ~ pi R h^2 (leading order)
    hs = 1e-6 * r
    assert sphere_volume_below(zc - r + hs, zc, r) == pytest.approx(np.pi * r * hs**2, rel=1e-5)
    # the factored slice formula equals the difference of the cap formula
    a = np.linspace(zc - 1.2 * r, zc + 1.1 * r, 57)
    b = a + 0.037 * r
    np.testing.assert_allclose(
        slice_volume_of_sphere(a, b, zc, r),
        sphere_volume_below(b, zc, r) - sphere_volume_below(a, zc, r),
        rtol=0,
        atol=1e-14 * full,
    )


@settings(max_examples=60, deadline=None)
@given(
    zc=st.floats(0.0, 1.0),
    dz_over_r=st.floats(0.01, 3.0),
    r=st.floats(1e-4, 1e-1),
    z0=st.floats(-1.0, 1.0),
)
def test_sliced_volumes_sum_to_sphere(zc, dz_over_r, r, z0):
    dz = dz_over_r * r
    z = z0 + r + zc * 20 * r  # inside the grid below
    g = SliceGrid.from_bounds(z0, z0 + 25 * r, dz, 1.0, 1.0)
    w = sliced_volumes(g, np.array([z]), r)
    full = 4 / 3 * np.pi * r**3
    assert w.volumes.min() >= 0.0
    assert abs(w.volumes.sum() - full) <= 1e-13 * full
    # each slice volume equals the cap difference over its edges
    p, k, v = w.triplets()
    e = g.edges
    np.testing.assert_allclose(v, sphere_volume_below(e[k + 1], z, r) - sphere_volume_below(e[k], z, r), rtol=0, atol=1e-13 * full)


def test_spheres_partly_outside():
    g = SliceGrid(z0=0.0, dz=R / 7, n=70, cell_x=1.0, cell_y=1.0)
    z = np.array([0.3 * R, g.top - 0.6 * R, -2 * R, g.top + 2 * R, 5 * R])
    w = sliced_volumes(g, z, R)
    expected = sphere_volume_below(g.top, z, R) - sphere_volume_below(g.z0, z, R)
    np.testing.assert_allclose(w.inside_volume, expected, rtol=1e-13, atol=0)
    assert w.width[2] == 0 and w.width[3] == 0
    assert w.volumes.shape[1] <= 2 * 7 + 2  # block, not dense


def _simple_cubic(nc, nlayers, d, z_bottom=0.0):
    ix, iy, iz = np.meshgrid(np.arange(nc), np.arange(nc), np.arange(nlayers), indexing="ij")
    x = (ix.ravel() + 0.5) * d
    y = (iy.ravel() + 0.5) * d
    z = z_bottom + (iz.ravel() + 0.5) * d
    return x, y, z


def test_volume_fraction_simple_cubic_lattice():
    nc, nl, per = 5, 6, 30
    x, y, z = _simple_cubic(nc, nl, D)
    g = SliceGrid(z0=0.0, dz=D / per, n=nl * per, cell_x=nc * D, cell_y=nc * D)
    phi = volume_fraction(sliced_volumes(g, z, R))
    # layer average pi/6 exactly
    layer = phi.reshape(nl, per).mean(axis=1)
    np.testing.assert_allclose(layer, np.pi / 6, rtol=1e-13)
    # per-slice profile: pointwise phi(z) = pi (R^2 - (z - zc)^2) / d^2 in each layer; its slice
    # average by 3-point Gauss-Legendre quadrature (exact for the quadratic, independent of the cap code)
    xg, wg = np.polynomial.legendre.leggauss(3)
    a, b = g.edges[:-1], g.edges[1:]
    zq = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * xg[None, :]
    zc = (np.floor(zq / D) + 0.5) * D
    pointwise = np.pi * (R**2 - (zq - zc) ** 2) / D**2
    expected = 0.5 * (pointwise * wg).sum(axis=1)
    np.testing.assert_allclose(phi, expected, rtol=0, atol=1e-12)
    assert np.max(np.abs(phi - expected)) < 1e-13


def test_volume_fraction_offset_grid_not_aligned():
    # slices not aligned with the layers; total solid volume still exact
    nc, nl = 4, 5
    x, y, z = _simple_cubic(nc, nl, D, z_bottom=0.0)
    g = SliceGrid.from_bounds(-0.37 * D, nl * D + 0.4 * D, D / 23.7, nc * D, nc * D)
    phi = volume_fraction(sliced_volumes(g, z, R))
    total = phi.sum() * g.slice_volume
    assert total == pytest.approx(z.size * np.pi * D**3 / 6, rel=1e-13)
    # interior point values match the analytic profile within a slice (slices fully inside a layer)
    c = g.centres
    inside_one_layer = np.floor((c - g.dz / 2) / D) == np.floor((c + g.dz / 2) / D)
    inside_one_layer &= (c > g.dz) & (c < nl * D - g.dz)
    lo, hi = c - g.dz / 2, c + g.dz / 2
    zc = (np.floor(c / D) + 0.5) * D
    A, B = lo - zc, hi - zc
    expected = np.pi / D**2 * (R**2 - (A * A + A * B + B * B) / 3)
    np.testing.assert_allclose(phi[inside_one_layer], expected[inside_one_layer], rtol=0, atol=1e-12)


def test_solid_average_and_fill():
    g = SliceGrid(z0=0.0, dz=D / 10, n=60, cell_x=10 * D, cell_y=10 * D)
    rng = np.random.default_rng(1)
    z = rng.uniform(R, 3 * D, 200)  # nothing above 3D + R
    w = sliced_volumes(g, z, R)
    v = np.column_stack([np.full(200, 0.7), -0.2 * np.ones(200), rng.normal(size=200)])
    avg = solid_average(w, v)
    occupied = volume_fraction(w) > 0
    np.testing.assert_allclose(avg[occupied, 0], 0.7, rtol=1e-14)
    np.testing.assert_allclose(avg[occupied, 1], -0.2, rtol=1e-14)
    assert np.all(avg[~occupied] == 0.0) and (~occupied).sum() > 10
    assert np.all(np.isnan(solid_average(w, v, fill_value=np.nan)[~occupied]))
    # a linear field v = z_p is averaged to the volume-weighted mean centre height
    vz = solid_average(w, z)
    p, k, vol = w.triplets()
    ref = np.bincount(k, vol * z[p], minlength=g.n) / np.maximum(np.bincount(k, vol, minlength=g.n), 1e-300)
    np.testing.assert_allclose(vz[occupied], ref[occupied], rtol=1e-13)


def test_force_density_conserves_total():
    g = SliceGrid(z0=0.0, dz=D / 30, n=300, cell_x=30 * D, cell_y=30 * D)
    rng = np.random.default_rng(2)
    z = rng.uniform(R, g.top - R, 5000)
    f = rng.normal(size=(5000, 3)) * 1e-3
    dens = force_density(sliced_volumes(g, z, R), f)
    total = dens.sum(axis=0) * g.slice_volume
    assert np.max(np.abs(total - f.sum(axis=0))) <= 1e-12 * np.abs(f).sum()
    # a single particle: density profile is its volume-fraction profile times f / V_p
    w1 = sliced_volumes(g, [0.0313], R)
    d1 = force_density(w1, [2.0])
    np.testing.assert_allclose(d1, 2.0 * volume_fraction(w1) / (np.pi * D**3 / 6), rtol=1e-13)
    # particle half outside: only the inside half counts
    wh = sliced_volumes(g, [0.0], R)
    assert force_density(wh, [1.0]).sum() * g.slice_volume == pytest.approx(0.5, rel=1e-13)
