"""Kinetic and contact stress profiles against analytic answers; sign conventions."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bedload.coarse import (
    SliceGrid,
    contact_stress,
    kinetic_stress,
    line_fractions,
    orient_fixed_contacts,
    pressure,
    shear_stress,
    sliced_volumes,
    volume_fraction,
)

D = 0.006
R = D / 2
RHO_P = 2500.0
M = RHO_P * np.pi * D**3 / 6
G = 9.81


# ----------------------------------------------------------------------------------------------
# granular gas: kinetic stress = - rho_p phi <v'v'>
# ----------------------------------------------------------------------------------------------
def _gas(n=20000, seed=3, temp=0.01, mean=(0.5, 0.0, 0.0)):
    rng = np.random.default_rng(seed)
    g = SliceGrid.from_bounds(0.0, 14 * D, D / 10, 30 * D, 30 * D)
    z = rng.uniform(2 * D, 12 * D, n)
    v = np.asarray(mean) + np.sqrt(temp) * rng.standard_normal((n, 3))
    return g, z, v


def test_granular_gas_kinetic_stress_equals_density_times_variance():
    temp = 0.01  # <v'^2> per component [m^2/s^2]
    g, z, v = _gas(temp=temp)
    n = z.size
    w = sliced_volumes(g, z, R)
    sig = kinetic_stress(g, z, R, M, v, weights=w)
    assert sig.shape == (g.n, 3, 3)
    np.testing.assert_allclose(sig, np.swapaxes(sig, 1, 2), rtol=0, atol=0)
    # expected integral over slices of sum_p m w_pk (v - vbar_k)^2 for iid velocities of variance T:
    # m T sum_k (W_k - Q_k / W_k), W_k = sum_p w_pk, Q_k = sum_p w_pk^2 (mean-removal bias included)
    p, k, vol = w.triplets()
    frac = vol / w.particle_volume[p]
    wk = np.bincount(k, frac, minlength=g.n)
    qk = np.bincount(k, frac**2, minlength=g.n)
    occ = wk > 0
    expect_total = M * temp * np.sum(wk[occ] - qk[occ] / wk[occ])
    integ = -sig.sum(axis=0) * g.slice_volume
    sd = np.sqrt(2.0 / n)  # relative sd of a sum of n chi^2_1 variables
    for a in range(3):
        assert abs(integ[a, a] / expect_total - 1.0) < 4 * sd, (a, integ[a, a] / expect_total)
    for a, b in ((0, 1), (0, 2), (1, 2)):
        assert abs(integ[a, b]) < 4 * M * temp * np.sqrt(n)
    # local: in the interior of the slab -sigma_ii(z) = rho_p phi(z) T (1 - 1/N_eff) per slice
    phi = volume_fraction(w)
    interior = (g.centres > 3 * D) & (g.centres < 11 * D)
    neff = wk[interior] ** 2 / qk[interior]
    for a in range(3):
        ratio = -sig[interior, a, a] / (RHO_P * phi[interior] * temp * (1 - 1 / neff))
        z_score = (ratio - 1.0) / np.sqrt(2.0 / neff)
        assert np.max(np.abs(z_score)) < 5.0
        # slab-interior average (correlated slices: use the particle count as the effective number)
        n_int = np.count_nonzero((z > 3 * D) & (z < 11 * D))
        assert abs(ratio.mean() - 1.0) < 5 * np.sqrt(2.0 / n_int)


def test_kinetic_stress_galilean_invariant_and_zero_for_rigid_translation():
    g, z, v = _gas(n=3000, seed=4)
    s1 = kinetic_stress(g, z, R, M, v)
    s2 = kinetic_stress(g, z, R, M, v + np.array([3.0, -1.0, 2.0]))
    np.testing.assert_allclose(s2, s1, rtol=0, atol=1e-11 * np.abs(s1).max())
    s0 = kinetic_stress(g, z, R, M, np.tile([1.2, 0.3, -0.4], (z.size, 1)))
    assert np.abs(s0).max() < 1e-12 * np.abs(s1).max()


def test_kinetic_shear_stress_sign_in_sheared_gas():
    # in a gas sheared downstream (v_x increasing with z) particles moving up carry a deficit of
    # streamwise velocity: v_x' = -c v_z', so <v_x' v_z'> < 0 and tau_p = sigma_xz > 0
    g, z, v = _gas(n=5000, seed=5)
    c = 0.4
    v[:, 0] = 0.5 - c * (v[:, 2] - v[:, 2].mean())
    sig = kinetic_stress(g, z, R, M, v)
    assert np.all(shear_stress(sig) >= -1e-15)
    assert shear_stress(sig).sum() > 0
    # exact: tau_p = c * (-sigma_zz) slice by slice, since v_x' = -c v_z' (both about the slice mean)
    np.testing.assert_allclose(shear_stress(sig), -c * sig[:, 2, 2], rtol=1e-9, atol=1e-12 * np.abs(sig).max())


# ----------------------------------------------------------------------------------------------
# static stack on a fixed sphere: -sigma_zz = weight above per unit area
# ----------------------------------------------------------------------------------------------
def _stack(n_mobile, slope=0.0, dz=D / 29.3):
    gvec = G * np.array([np.sin(slope), 0.0, -np.cos(slope)])
    zf = R  # fixed sphere centre
    zc = zf + D * np.arange(1, n_mobile + 1)  # mobile centres, touching
    area = (2 * D) ** 2
    g = SliceGrid.from_bounds(0.0, zc[-1] + D, dz, 2 * D, 2 * D)
    # mobile-mobile contacts: i = lower, j = upper, force on upper by lower holds the spheres above
    z_i = zc[:-1]
    branch = np.tile([0.0, 0.0, D], (n_mobile - 1, 1))
    above = np.arange(n_mobile - 1, 0, -1)  # spheres from j upwards
    force = -above[:, None] * M * gvec[None, :]
    # contact with the fixed sphere: i = lowest mobile sphere, j = fixed, force on fixed by i
    z_i = np.concatenate([z_i, [zc[0]]])
    branch = np.vstack([branch, [0.0, 0.0, -D]])
    force = np.vstack([force, n_mobile * M * gvec])
    fixed = np.zeros(n_mobile, dtype=bool)
    fixed[-1] = True
    return g, zc, z_i, branch, force, fixed, area, gvec


def _piecewise_slice_average(g, intervals):
    """Exact slice averages of a piecewise-constant profile given as (z_lo, z_hi, value)."""
    e = g.edges
    out = np.zeros(g.n)
    for lo, hi, val in intervals:
        out += val * np.clip(np.minimum(e[1:], hi) - np.maximum(e[:-1], lo), 0, None) / g.dz
    return out


@pytest.mark.parametrize("slope", [0.0, 0.05, 0.3])
def test_static_stack_pressure_is_weight_above(slope):
    n_mob = 8
    g, zc, z_i, b, f, fixed, area, gvec = _stack(n_mob, slope)
    cs = contact_stress(g, z_i, b, f, fixed=fixed, radius_i=R, radius_j=R)
    p = pressure(cs.sigma)
    tau = shear_stress(cs.sigma)
    w = M * G / area  # one sphere's weight per area
    # analytic profile: between centres z_{k-1}, z_k the weight of spheres k..N; from the contact
    # point with the fixed sphere (z = D) to z_1 all N spheres
    intervals = [(D, zc[0], n_mob * w)] + [(zc[k - 1], zc[k], (n_mob - k) * w) for k in range(1, n_mob)]
    expected = _piecewise_slice_average(g, intervals)
    np.testing.assert_allclose(p, np.cos(slope) * expected, rtol=0, atol=1e-12 * n_mob * w)
    np.testing.assert_allclose(tau, np.sin(slope) * expected, rtol=0, atol=1e-12 * n_mob * w)
    # slices strictly between two centres carry exactly the weight above
    e = g.edges
    for k in range(1, n_mob):
        pure = (e[:-1] > zc[k - 1]) & (e[1:] < zc[k])
        assert pure.sum() > 20
        np.testing.assert_allclose(p[pure], np.cos(slope) * (n_mob - k) * w, rtol=1e-12)
    assert np.all(p[e[1:] < D] == 0.0) and np.all(p[e[:-1] > zc[-1]] == 0.0)
    # basal traction: total weight per area, pointing down (and downstream on a slope)
    np.testing.assert_allclose(cs.basal_traction, n_mob * M * gvec / area, rtol=1e-14, atol=1e-14 * n_mob * w)
    assert -cs.basal_traction[2] == pytest.approx(n_mob * w * np.cos(slope), rel=1e-14)
    # mu = tau / P = tan(slope) wherever stressed
    stressed = p > 1e-9 * w
    np.testing.assert_allclose(tau[stressed] / p[stressed], np.tan(slope), rtol=1e-12, atol=1e-15)
    # a vertical stack has no other stress components
    assert np.abs(cs.sigma[:, 1, :]).max() == 0.0 and np.abs(cs.sigma[:, :, 0]).max() == 0.0


def test_fixed_contact_given_as_offset_or_swapped():
    g, zc, z_i, b, f, fixed, area, gvec = _stack(5)
    ref = contact_stress(g, z_i, b, f, fixed=fixed, radius_i=R, radius_j=R)
    off = np.zeros_like(b)
    off[-1] = 0.5 * b[-1]
    by_off = contact_stress(g, z_i, b, f, fixed=fixed, contact_offset=off)
    np.testing.assert_array_equal(by_off.sigma, ref.sigma)
    # same contacts described from the other side (i = fixed for the bottom contact, i = upper for others)
    z_sw = z_i + b[:, 2]
    zi2, b2, f2, fx2, keep = orient_fixed_contacts(z_sw, -b, -f, fixed_i=fixed, fixed_j=np.zeros_like(fixed))
    assert keep.all() and np.array_equal(fx2, fixed)
    sw = contact_stress(g, zi2, b2, f2, fixed=fx2, radius_i=R, radius_j=R)
    np.testing.assert_allclose(sw.sigma, ref.sigma, rtol=0, atol=1e-13 * np.abs(ref.sigma).max())
    np.testing.assert_allclose(sw.basal_traction, ref.basal_traction, rtol=1e-15)
    # fixed-fixed contacts are dropped
    *_, keep = orient_fixed_contacts(z_i, b, f, np.ones(5, bool), np.ones(5, bool))
    assert not keep.any()
    with pytest.raises(ValueError):
        contact_stress(g, z_i, b, f, fixed=fixed)


def test_overlapping_fixed_contact_point_is_mid_overlap():
    g = SliceGrid(z0=0.0, dz=D / 100, n=300, cell_x=D, cell_y=D)
    # mobile sphere (R) at z = 0.0095, fixed sphere (radius R/2) at z = 0.0095 - 0.0042: overlap
    rj = R / 2
    dist = 0.0042
    delta = R + rj - dist
    cs = contact_stress(g, [0.0095], [[0, 0, -dist]], [[0, 0, -1.0]], fixed=[True], radius_i=R, radius_j=rj)
    seg = R - delta / 2
    # integrated -sigma_zz over z = |f| * segment length
    assert pressure(cs.sigma).sum() * g.slice_volume == pytest.approx(1.0 * seg, rel=1e-12)
    nz = np.nonzero(pressure(cs.sigma))[0]
    assert g.edges[nz[0]] <= 0.0095 - seg < g.edges[nz[0] + 1]


def test_sliding_layers_shear_sign():
    # an upper layer sliding downstream (+x) over a lower one: friction on each upper grain by the
    # lower grain opposes the relative sliding (points upstream), the normal force pushes it up
    rng = np.random.default_rng(6)
    n = 2000
    g = SliceGrid.from_bounds(0.0, 3 * D, D / 30, 20 * D, 20 * D)
    theta = rng.uniform(0, 0.5, n)  # branch tilt from vertical
    psi = rng.uniform(0, 2 * np.pi, n)
    nrm = np.column_stack([np.sin(theta) * np.cos(psi), np.sin(theta) * np.sin(psi), np.cos(theta)])
    b = D * nrm
    vrel = np.array([1.0, 0.0, 0.0])  # velocity of upper (j) relative to lower (i)
    vt = vrel - (nrm @ vrel)[:, None] * nrm
    t_hat = vt / np.linalg.norm(vt, axis=1)[:, None]
    fn = rng.uniform(0.5, 1.5, n)
    f = fn[:, None] * nrm - 0.4 * fn[:, None] * t_hat  # force on upper by lower
    cs = contact_stress(g, np.full(n, D), b, f)
    tau, p = shear_stress(cs.sigma), pressure(cs.sigma)
    layer = p > 0
    assert np.all(tau[layer] > 0) and np.all(p[layer] > 0)
    mu = tau.sum() / p.sum()
    assert 0.2 < mu < 0.6


# ----------------------------------------------------------------------------------------------
# isotropic synthetic contacts in a box: virial, isotropy
# ----------------------------------------------------------------------------------------------
def test_isotropic_contacts_virial_and_isotropy():
    rng = np.random.default_rng(7)
    mc = 100_000
    lx = ly = 20 * D
    height = 20 * D
    g = SliceGrid.from_bounds(0.0, height, D / 30, lx, ly)
    z_i = rng.uniform(D, height - D, mc)
    nrm = rng.standard_normal((mc, 3))
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    length = rng.uniform(0.9 * D, D, mc)
    fmag = rng.uniform(0.5, 1.5, mc)
    b = length[:, None] * nrm
    f = fmag[:, None] * nrm  # repulsive: force on j along the branch from i to j
    sig = contact_stress(g, z_i, b, f).sigma
    vol = g.area * (g.top - g.z0)
    mean_sig = sig.sum(axis=0) * g.slice_volume / vol
    virial = -np.einsum("ci,cj->ij", f, b) / vol
    np.testing.assert_allclose(mean_sig, virial, rtol=0, atol=1e-12 * np.abs(virial).max())
    fl = fmag * length
    p_iso = -np.trace(virial) / 3
    assert p_iso > 0 and np.all(np.diag(mean_sig) < 0)
    sd_diag = np.sqrt(np.sum(fl**2) * 4 / 45) / vol  # var(n_i^2) = 4/45
    sd_off = np.sqrt(np.sum(fl**2) / 15) / vol  # var(n_i n_j) = 1/15
    for a in range(3):
        assert abs(-mean_sig[a, a] - p_iso) < 5 * sd_diag
    for a, c in ((0, 1), (0, 2), (1, 2)):
        assert abs(mean_sig[a, c]) < 5 * sd_off
    assert 5 * sd_diag < 0.02 * p_iso  # the test is sharp
    # interior slices (no contacts' segments end-effects): sigma_zz uniform at the mean interior level
    interior = (g.centres > 3 * D) & (g.centres < height - 3 * D)
    assert np.std(pressure(sig)[interior]) < 0.05 * pressure(sig)[interior].mean()


# ----------------------------------------------------------------------------------------------
# conservation of the line integral (property test)
# ----------------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    dz_over_d=st.floats(0.01, 1.5),
    ncontacts=st.integers(1, 300),
    z0=st.floats(-0.5, 0.5),
)
def test_line_integral_conserves_total(seed, dz_over_d, ncontacts, z0):
    rng = np.random.default_rng(seed)
    dz = dz_over_d * D
    g = SliceGrid.from_bounds(z0, z0 + 12 * D, dz, 7 * D, 5 * D)
    z_i = z0 + rng.uniform(1.01 * D, 10.99 * D, ncontacts)
    b = rng.uniform(-D, D, (ncontacts, 3))
    b[: ncontacts // 5, 2] = 0.0  # horizontal branches
    kedge = rng.integers(0, g.n, ncontacts // 7)
    z_i[: kedge.size] = g.edges[kedge]  # centres exactly on slice edges
    f = rng.standard_normal((ncontacts, 3))
    fixed = rng.random(ncontacts) < 0.2
    cs = contact_stress(g, z_i, b, f, fixed=fixed, radius_i=R, radius_j=R)
    dist = np.linalg.norm(b, axis=1)
    s = np.where(fixed, (R - 0.5 * (2 * R - dist)) / dist, 1.0)
    seg = b * s[:, None]
    total = -np.einsum("ci,cj->ij", f, seg)
    scale = np.einsum("ci,cj->ij", np.abs(f), np.abs(seg)).max()
    np.testing.assert_allclose(cs.sigma.sum(axis=0) * g.slice_volume, total, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(cs.basal_traction, f[fixed].sum(axis=0) / g.area, rtol=0, atol=1e-12 * np.abs(f).sum() / g.area)


def test_horizontal_branch_goes_to_its_slice_and_outside_part_dropped():
    g = SliceGrid(z0=0.0, dz=0.001, n=10, cell_x=1.0, cell_y=1.0)
    cs = contact_stress(g, [0.0035, 0.004], [[0.002, 0, 0], [0.001, 0, 0]], [[-1.0, 0, 0], [-2.0, 0, 0]])
    xx = cs.sigma[:, 0, 0] * g.slice_volume
    np.testing.assert_allclose(xx, np.eye(10)[3] * 0.002 + np.eye(10)[4] * 0.002, rtol=1e-14, atol=0)
    # half of a vertical branch below the grid: only the inside half counts
    cs2 = contact_stress(g, [-0.002], [[0, 0, 0.004]], [[0, 0, 1.0]])
    assert pressure(cs2.sigma).sum() * g.slice_volume == pytest.approx(0.002, rel=1e-13)
    # line fractions: a segment crossing 3 slices
    parts = list(line_fractions(g, np.array([0.0015]), np.array([0.002])))
    ks = np.concatenate([p[1] for p in parts])
    fr = np.concatenate([p[2] for p in parts])
    np.testing.assert_array_equal(ks, [1, 2, 3])
    np.testing.assert_allclose(fr, [0.25, 0.5, 0.25], rtol=1e-12)


def test_empty_inputs_give_zero_profiles():
    g = SliceGrid(z0=0.0, dz=0.001, n=10, cell_x=1.0, cell_y=1.0)
    w = sliced_volumes(g, np.zeros(0), R)
    assert volume_fraction(w).shape == (10,) and not volume_fraction(w).any()
    assert kinetic_stress(g, np.zeros(0), R, M, np.zeros((0, 3))).shape == (10, 3, 3)
    cs = contact_stress(g, np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), fixed=np.zeros(0, bool))
    assert cs.sigma.shape == (10, 3, 3) and not cs.sigma.any() and not cs.basal_traction.any()
