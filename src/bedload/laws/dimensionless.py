"""Dimensionless numbers of the granular rheology (paper eqs. Ieq, Steq, req and section 3).

Shear rate gamma in 1/s, diameter d in m, densities in kg/m^3, granular pressure P in Pa, nu_f in m^2/s.
"""

from __future__ import annotations

import numpy as np

TURBULENT_DRAG_COEFFICIENT = 0.44
"""Constant C_D of the turbulent inertial number and of r, before hindrance (DESIGN section 2)."""


def hindered_turbulent_drag(phi, exponent=3.1):
    """C_D = 0.44 (1 - phi)^(-3.1) used in I_turb and r (-)."""
    return TURBULENT_DRAG_COEFFICIENT * (1.0 - np.asarray(phi, dtype=float)) ** (-exponent)


def _safe_div(a, b):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(a, dtype=float) / np.asarray(b, dtype=float)


def inertial_dry(shear_rate, d, rho_p, pressure):
    """I_dry = gamma d sqrt(rho_p / P) (-)."""
    return np.abs(shear_rate) * d * np.sqrt(_safe_div(rho_p, pressure))


def inertial_turbulent(shear_rate, d, rho_f, drag_coefficient, pressure):
    """I_turb = gamma d sqrt(rho_f C_D / P) (-)."""
    return np.abs(shear_rate) * d * np.sqrt(_safe_div(rho_f * np.asarray(drag_coefficient), pressure))


def inertial_viscous(shear_rate, rho_f, nu_f, pressure):
    """I_visc = eta_f gamma / P with eta_f = rho_f nu_f (-)."""
    return _safe_div(rho_f * nu_f * np.abs(shear_rate), pressure)


def stokes_number(d, rho_p, pressure, rho_f, nu_f):
    """St = d sqrt(rho_p P) / eta_f (-)."""
    return d * np.sqrt(rho_p * np.asarray(pressure, dtype=float)) / (rho_f * nu_f)


def density_ratio_number(rho_p, rho_f, drag_coefficient):
    """r = sqrt(rho_p / (rho_f C_D)) (-)."""
    return np.sqrt(rho_p / (rho_f * np.asarray(drag_coefficient, dtype=float)))
