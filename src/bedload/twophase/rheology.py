"""The regularised mu(I) closure of the Euler-Euler model and its inverse.

The model never needs mu(I) forwards: the granular stress ratio mu = tau_p / P_p is known from the momentum
balances and the rheology is used backwards, I = I(mu). The plain law (bedload.laws.rheology) has
I(mu) = 0 for every mu <= mu_s (a yield stress: the static bed is undetermined and the inverse has a kink at
mu_s). The model regularises it as a viscous creep below the regularisation inertial number I_reg:

    mu_reg(I) = mu(I) * I / (I + I_reg)

so that mu_reg ~ mu_s I / I_reg for I << I_reg (tau_p proportional to the shear rate: a Newtonian creep with
viscosity mu_s P_p d sqrt(rho_p / P_p) / I_reg) and mu_reg = mu(I) (1 - I_reg/I + ...) for I >> I_reg.
mu_reg is smooth and strictly increasing from 0 to mu_2, so its inverse exists for every 0 <= mu < mu_2.
With mu(I) = mu_s + (mu_2 - mu_s) I/(I + I0) the inverse is the positive root of

    (mu_2 - mu) I^2 + (mu_s I0 - mu (I0 + I_reg)) I - mu I0 I_reg = 0.

Here mu(I) is :meth:`bedload.laws.rheology.Rheology.mu` (tests check the round trip against it).
"""

from __future__ import annotations

import numpy as np

from bedload.laws.rheology import Rheology


def regularised_friction(rheology: Rheology, inertial, regularisation):
    """mu_reg(I) = mu(I) I / (I + I_reg) (-)."""
    inertial = np.asarray(inertial, dtype=float)
    return rheology.mu(inertial) * inertial / (inertial + regularisation)


def inertial_from_regularised_friction(rheology: Rheology, mu, regularisation):
    """Inverse of :func:`regularised_friction`: I >= 0 for 0 <= mu < mu_2, inf for mu >= mu_2 (-)."""
    mu = np.clip(np.asarray(mu, dtype=float), 0.0, None)
    i0, mu_s, mu_2 = rheology.i0, rheology.mu_s, rheology.mu_2
    a = mu_2 - mu
    b = mu_s * i0 - mu * (i0 + regularisation)
    c = -mu * i0 * regularisation
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(b * b - 4.0 * a * c)
        # stable forms of the positive root for b < 0 and b >= 0
        root = np.where(b < 0, (-b + disc) / (2.0 * a), (2.0 * -c) / (b + disc))
    root = np.where(mu == 0.0, 0.0, root)
    return np.where(a <= 0.0, np.inf, root)


def regularised_friction_slope(rheology: Rheology, inertial, regularisation):
    """d mu_reg / dI (-): mu'(I) I/(I + I_reg) + mu(I) I_reg/(I + I_reg)^2."""
    inertial = np.asarray(inertial, dtype=float)
    r = rheology
    dmu = (r.mu_2 - r.mu_s) * r.i0 / (inertial + r.i0) ** 2
    return dmu * inertial / (inertial + regularisation) + r.mu(inertial) * regularisation / (
        inertial + regularisation) ** 2
