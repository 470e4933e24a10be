"""Sediment transport numbers and empirical transport laws.

Shields number theta = tau / ((rho_p - rho_f) g d); Einstein number Qs* = Qs / (d sqrt((rho_p/rho_f - 1) g d))
(Einstein 1942); Meyer-Peter & Mueller (1948) Qs* = 8 (theta - 0.047)^1.5; Wong & Parker (2006)
Qs* = 3.97 (theta - 0.0495)^1.5.
"""

from __future__ import annotations

import numpy as np

from bedload.constants import GRAVITY


def shields_number(bed_shear_stress, d, rho_p, rho_f, g=GRAVITY):
    """theta = tau / ((rho_p - rho_f) g d) (-); tau in Pa."""
    return np.asarray(bed_shear_stress, dtype=float) / ((rho_p - rho_f) * g * d)


def einstein_number(qs, d, rho_p, rho_f, g=GRAVITY):
    """Qs* = Qs / (d sqrt((rho_p/rho_f - 1) g d)) (-); Qs in m^2/s."""
    return np.asarray(qs, dtype=float) / (d * np.sqrt((rho_p / rho_f - 1.0) * g * d))


def transport_rate(z, phi, vx):
    """Qs = integral phi <v_x> dz (m^2/s) by the trapezoidal rule; z in m, vx in m/s."""
    return float(np.trapezoid(np.asarray(phi) * np.asarray(vx), np.asarray(z)))


def excess_shields_power_law(theta, coefficient, critical, exponent=1.5):
    """Qs* = coefficient (theta - critical)^exponent, 0 below the critical Shields number."""
    excess = np.clip(np.asarray(theta, dtype=float) - critical, 0.0, None)
    return coefficient * excess**exponent


def meyer_peter_muller(theta):
    """Meyer-Peter & Mueller (1948): Qs* = 8 (theta - 0.047)^1.5."""
    return excess_shields_power_law(theta, 8.0, 0.047)


def wong_parker(theta):
    """Wong & Parker (2006) re-analysis of MPM: Qs* = 3.97 (theta - 0.0495)^1.5."""
    return excess_shields_power_law(theta, 3.97, 0.0495)


def shear_velocity(depth, slope, g=GRAVITY):
    """u* = sqrt(g H sin(alpha)) (m/s) from the depth-slope product; depth H in m, slope in rad."""
    return np.sqrt(g * depth * np.sin(slope))


def suspension_number(settling_velocity, shear_velocity):
    """S* = w_s / u* (-): above ~2 particles stay in bedload, below ~1 they go into suspension."""
    return settling_velocity / shear_velocity
