"""Clear-water column of a case: the fluid alone over a fixed, impermeable bed at the nominal bed top."""

from __future__ import annotations

import numpy as np
import xarray as xr

import bedload
from bedload.case import Case
from bedload.fluid.column import FluidColumn


def clear_water_profile(case: Case, cells: int | None = None) -> xr.Dataset:
    """Steady turbulent clear-water flow of depth H = water_depth d over a smooth bed (u(0) = 0).

    Returns a Dataset with ``vx_f``, ``reynolds_stress``, ``viscous_stress`` on coordinate ``z`` (m above the
    bed) and the scalar ``shields`` (max R_xz / ((rho_p - rho_f) g d)).
    """
    depth = case.channel.water_depth * case.d
    n = cells or max(200, int(round(depth / (case.d / 20.0))))
    f = case.fluid
    s = np.linspace(0.0, 1.0, n + 1)
    z = depth * np.expm1(6.0 * s) / np.expm1(6.0)     # refined towards the wall for the viscous sublayer
    column = FluidColumn(z, rho_f=f.density, nu_f=f.viscosity, slope=case.channel.slope, kappa=f.kappa,
                         mixing_phi_max=f.mixing_phi_max)
    state = column.steady()
    interp = lambda face_values: np.interp(column.z, column.z_faces, face_values)  # noqa: E731
    theta = column.shields_number(case.particles.density, case.d)
    ds = xr.Dataset(
        {
            "vx_f": ("z", state.u, {"units": "m/s", "long_name": "fluid streamwise velocity"}),
            "reynolds_stress": ("z", interp(state.reynolds_stress), {"units": "Pa", "long_name": "Reynolds shear stress R_xz"}),
            "viscous_stress": ("z", interp(state.viscous_stress), {"units": "Pa", "long_name": "viscous shear stress S_xz"}),
            "shields": ((), theta, {"units": "1", "long_name": "Shields number max(R_xz)/((rho_p-rho_f) g d)"}),
        },
        coords={"z": ("z", column.z, {"units": "m", "long_name": "height above the bed"})},
        attrs={"case": case.to_toml(), "bedload_version": bedload.__version__, "title": "clear-water column"},
    )
    return ds
