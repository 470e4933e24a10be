"""A static DEM bed on a slope below its friction angle: coarse-grained P_p and tau_p = weight above.

The grains rest on the fixed rough bottom of a 4 d x 4 d periodic cell (about 5 layers), slope 0.1 rad,
contact friction 0.5. Buoyancy is emulated by reducing the wall-normal gravity by rho_f / rho_p (the
streamwise weight is not reduced, as in the coupled model). In static equilibrium the momentum flux
through a horizontal plane is the weight of the grains above it, so

    P_p(z)   = (rho_p - rho_f) g cos(a) int_z^top phi dz'
    tau_p(z) = rho_p g sin(a) int_z^top phi dz'

with phi the sliced solid fraction of the mobile grains. Per slice the two sides differ by where a
grain's weight is placed (its centre for the stress, its volume for phi), a local effect that averages
out over one diameter; the test compares one-diameter running means in the bulk of the bed.
"""

import math

import numpy as np
import pytest

from bedload.coarse import SliceGrid, contact_stress, kinetic_stress, pressure, shear_stress, sliced_volumes, volume_fraction
from bedload.dem import DemParams, build_bed
from bedload.rheology.analysis import upper_integral

D = 1e-3
RHO_P, RHO_F = 2500.0, 1000.0
G = 9.81
SLOPE = 0.1


@pytest.fixture(scope="module")
def static_bed():
    gz = G * math.cos(SLOPE) * (1.0 - RHO_F / RHO_P)
    p = DemParams(diameter=D, density=RHO_P, restitution=0.5, friction=0.5, stiffness_n=200.0, time_step=None,
                  gravity=(G * math.sin(SLOPE), 0.0, -gz), cell_x=4 * D, cell_y=4 * D)
    n = int(round(5 * 16 * 0.6 / (math.pi / 6)))
    bed = build_bed(p, n, seed=3)
    s = bed.system
    s.run(24000)  # about 0.43 s: the tilted bed rearranges, then rests
    ke = s.kinetic_energy() / (n * p.mass * G * D)
    pos = s.positions.numpy().astype(float)
    fixed = s.fixed.numpy().astype(bool)
    mob = ~fixed
    grid = SliceGrid.from_bounds(0.0, pos[:, 2].max() + D, D / 30, p.cell_x, p.cell_y)
    c = s.contacts()
    con = contact_stress(grid, pos[c.i, 2], c.branch, -c.force, fixed=fixed[c.j],
                         contact_offset=c.contact_point - pos[c.i])
    kin = kinetic_stress(grid, pos[mob, 2], 0.5 * D, p.mass, s.velocities.numpy()[mob])
    sigma = con.sigma + kin
    phi = volume_fraction(sliced_volumes(grid, pos[mob, 2], 0.5 * D))
    above = upper_integral(grid.centres, phi, grid.dz, grid.top)
    return dict(grid=grid, sigma=sigma, phi=phi, above=above, ke=ke, basal=con.basal_traction, gz=gz,
                positions=pos[mob])


def _bulk(b):
    z = b["grid"].centres
    top = z[np.flatnonzero(b["phi"] > 0.3).max()]
    return (z > 2.0 * D) & (z < top - 1.5 * D), top   # above the fixed spheres (tops up to 1.35 d)


def _running_mean(values, n=30):
    return np.convolve(values, np.ones(n) / n, mode="same")


def test_bed_is_at_rest(static_bed):
    assert static_bed["ke"] < 1e-9  # kinetic energy per grain / (m g d)


def test_pressure_and_shear_stress_equal_the_weight_above(static_bed):
    b = static_bed
    bulk, top = _bulk(b)
    assert top > 5 * D and bulk.sum() > 60
    p_expected = (RHO_P - RHO_F) * G * math.cos(SLOPE) * b["above"]
    tau_expected = RHO_P * G * math.sin(SLOPE) * b["above"]
    p = pressure(b["sigma"])
    tau = shear_stress(b["sigma"])
    err_p = np.abs(_running_mean(p)[bulk] / _running_mean(p_expected)[bulk] - 1.0).max()
    err_tau = np.abs(_running_mean(tau)[bulk] / _running_mean(tau_expected)[bulk] - 1.0).max()
    assert err_p < 0.02, err_p        # measured 1.0 %
    assert err_tau < 0.02, err_tau    # measured 1.1 %


def test_stress_ratio_is_the_slope_ratio_in_every_slice(static_bed):
    """At rest every contact network carries the x and z weight in the same proportion."""
    b = static_bed
    bulk, _ = _bulk(b)
    mu = shear_stress(b["sigma"])[bulk] / pressure(b["sigma"])[bulk]
    expected = G * math.sin(SLOPE) / b["gz"]
    np.testing.assert_allclose(mu, expected, rtol=2e-3)


def test_basal_traction_is_the_total_weight(static_bed):
    b = static_bed
    total = b["phi"].sum() * b["grid"].dz
    np.testing.assert_allclose(b["basal"][2], -(RHO_P - RHO_F) * G * math.cos(SLOPE) * total, rtol=1e-3)
    np.testing.assert_allclose(b["basal"][0], RHO_P * G * math.sin(SLOPE) * total, rtol=1e-3)


def test_centre_weighted_load_closes_the_balance_in_every_slice(static_bed):
    """With each grain's load placed at its centre (as the line-integral stress places it), the balance
    holds slice by slice, the surface included, with no smoothing."""
    from bedload.coupling.averaging import load_above

    b = static_bed
    grid = b["grid"]
    pos = b["positions"]
    mass = RHO_P * math.pi * D**3 / 6
    load = load_above(grid, pos[:, 2], np.tile([mass * G * math.sin(SLOPE), 0.0, -mass * b["gz"]], (len(pos), 1)))
    z = grid.centres
    loaded = (z > 1.5 * D) & (-load[:, 2] > 0.05 * -load[:, 2].max())   # from the bed to near its top
    err_p = np.abs(pressure(b["sigma"])[loaded] / -load[loaded, 2] - 1.0).max()
    err_tau = np.abs(shear_stress(b["sigma"])[loaded] / load[loaded, 0] - 1.0).max()
    assert err_p < 2e-3, err_p    # measured 6e-4
    assert err_tau < 2e-3, err_tau
