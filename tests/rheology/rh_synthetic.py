"""Synthetic profiles datasets (the layout of RUN/profiles.nc) with known analytic fields."""

import math

import numpy as np
import xarray as xr

from bedload.case import case_from_dict
from bedload.constants import GRAVITY

CASE = {"name": "synthetic", "channel": {"cell_length": 4, "cell_width": 4, "mobile_layers": 5, "water_depth": 6}}


def synthetic_case(**updates):
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in CASE.items()}
    for section, values in updates.items():
        data.setdefault(section, {}).update(values)
    return case_from_dict(data)


def synthetic_profiles(case=None, phi0=0.6, u_top=0.5, stderr=0.0, shields=0.3):
    """phi = phi0 (1 - z/H) below H = bed top + d (0 above), vx_p = u_top (z/H)^2, a Reynolds stress
    rising above the bed, a small viscous stress, and tau_p chosen so that the mixture momentum balance
    (paper eq. mixtureXZ_INT) holds exactly with the analytic integral int_z^h phi dz'; P_p = the buoyant
    weight above (wall-normal balance). Returns (dataset, dict of the analytic fields)."""
    case = synthetic_case() if case is None else case
    d, h = case.d, case.free_surface
    dz = case.numerics.slice_thickness * d
    n = int(math.ceil(h / dz - 1e-9))
    z = (np.arange(n) + 0.5) * dz
    big_h = case.bed_top + d
    phi = np.where(z < big_h, phi0 * (1 - z / big_h), 0.0)
    integral = np.where(z < big_h, phi0 * (big_h - z) ** 2 / (2 * big_h), 0.0)
    rho_p, rho_f = case.particles.density, case.fluid.density
    a = case.channel.slope
    slope_term = GRAVITY * math.sin(a) * (rho_f * (h - z) + (rho_p - rho_f) * integral)
    rxz = 0.8 * slope_term * np.clip((z - case.bed_top + 2 * d) / (3 * d), 0, 1)
    sxz = 1e-3 * slope_term
    tau = slope_term - rxz - sxz
    p = (rho_p - rho_f) * GRAVITY * math.cos(a) * integral
    vx = u_top * (z / big_h) ** 2
    sigma_kin = np.zeros((n, 3, 3))
    sigma_con = np.zeros((n, 3, 3))
    sigma_kin[:, 0, 2] = 0.25 * tau
    sigma_con[:, 0, 2] = 0.75 * tau
    sigma_kin[:, 2, 2] = -0.1 * p
    sigma_con[:, 2, 2] = -0.9 * p
    sigma_kin[:, 2, 0] = sigma_kin[:, 0, 2]
    sigma_con[:, 2, 0] = sigma_con[:, 0, 2]
    data = {
        "phi": ("z", phi), "vx_p": ("z", vx), "vx_f": ("z", vx * 2), "drag_density": ("z", np.zeros(n)),
        "reynolds_stress": ("z", rxz), "viscous_stress": ("z", sxz),
        "sigma_kin": (("z", "i", "j"), sigma_kin), "sigma_con": (("z", "i", "j"), sigma_con),
        "basal_traction": ("i", np.array([tau[0], 0.0, -p[0]])),
        "qs": ((), 1e-4), "qs_star": ((), 0.2), "shields": ((), shields),
    }
    for name in list(data):
        dims, values = data[name]
        data[name + "_stderr"] = (dims, np.full(np.shape(values), stderr))
    ds = xr.Dataset({k: (dims, np.asarray(v, dtype=float), {"units": "-", "long_name": k}) for k, (dims, v) in data.items()},
                    coords={"z": ("z", z, {"units": "m"}), "i": ("i", ["x", "y", "z"]), "j": ("j", ["x", "y", "z"])},
                    attrs={"case": case.to_toml(), "bedload_version": "test", "case_name": case.name,
                           "free_surface": h, "slice_thickness": dz, "bed_top": case.bed_top, "samples": 100})
    truth = dict(z=z, phi=phi, tau=tau, p=p, rxz=rxz, sxz=sxz, slope_term=slope_term, big_h=big_h,
                 gamma=2 * u_top * z / big_h**2, dz=dz, d=d, h=h)
    return ds, truth


def write_run(run_dir, ds):
    """A run directory holding only profiles.nc (what `bedload analyze` needs)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(run_dir / "profiles.nc", engine="h5netcdf")
    return run_dir
