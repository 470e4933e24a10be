"""The mu(I) and phi(I) dense granular rheology (paper eqs. muIeq, phiIeq, phiIModif).

mu(I) = mu_s + (mu_2 - mu_s) / (1 + I0 / I)         (Jop et al. 2006)
phi(I) = phi_max - a I                               (classical, Da Cruz et al. 2005)
phi(I) = phi_max / (1 + b I)                         (bedload, Maurin et al. 2016 eq. phiIModif)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np


def friction_coefficient(inertial, mu_s, mu_2, i0):
    """mu(I) = mu_s + (mu_2 - mu_s)/(1 + I0/I) (-); mu(0) = mu_s, mu(inf) = mu_2."""
    inertial = np.asarray(inertial, dtype=float)
    return mu_s + (mu_2 - mu_s) * inertial / (inertial + i0)


def inertial_from_friction(mu, mu_s, mu_2, i0):
    """Inverse of mu(I): I = I0 (mu - mu_s)/(mu_2 - mu); 0 for mu <= mu_s, inf for mu >= mu_2."""
    mu = np.asarray(mu, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inertial = i0 * (mu - mu_s) / (mu_2 - mu)
    inertial = np.where(mu <= mu_s, 0.0, inertial)
    return np.where(mu >= mu_2, np.inf, inertial)


def volume_fraction_linear(inertial, phi_max, a):
    """Classical phi(I) = phi_max - a I (-); negative for I > phi_max / a."""
    return phi_max - a * np.asarray(inertial, dtype=float)


def inertial_from_volume_fraction_linear(phi, phi_max, a):
    """Inverse of the classical law: I = (phi_max - phi)/a."""
    return (phi_max - np.asarray(phi, dtype=float)) / a


def volume_fraction_bedload(inertial, phi_max, b):
    """Bedload phi(I) = phi_max/(1 + b I) (-), positive for every I."""
    return phi_max / (1.0 + b * np.asarray(inertial, dtype=float))


def inertial_from_volume_fraction_bedload(phi, phi_max, b):
    """Inverse of the bedload law: I = (phi_max/phi - 1)/b."""
    return (phi_max / np.asarray(phi, dtype=float) - 1.0) / b


@dataclass(frozen=True)
class Rheology:
    """A mu(I), phi(I) parameter set. ``dilatancy`` is the phi(I) coefficient: b (bedload) or a (linear)."""

    mu_s: float
    mu_2: float
    i0: float
    phi_max: float
    dilatancy: float
    phi_form: Literal["bedload", "linear"] = "bedload"

    def mu(self, inertial):
        return friction_coefficient(inertial, self.mu_s, self.mu_2, self.i0)

    def inertial_from_mu(self, mu):
        return inertial_from_friction(mu, self.mu_s, self.mu_2, self.i0)

    def phi(self, inertial):
        if self.phi_form == "bedload":
            return volume_fraction_bedload(inertial, self.phi_max, self.dilatancy)
        return volume_fraction_linear(inertial, self.phi_max, self.dilatancy)

    def inertial_from_phi(self, phi):
        if self.phi_form == "bedload":
            return inertial_from_volume_fraction_bedload(phi, self.phi_max, self.dilatancy)
        return inertial_from_volume_fraction_linear(phi, self.phi_max, self.dilatancy)

    @property
    def max_inertial(self) -> float:
        """Largest I with phi(I) > 0: inf for the bedload form, phi_max/a for the linear one."""
        return np.inf if self.phi_form == "bedload" else self.phi_max / self.dilatancy


PAPER_BEDLOAD = Rheology(mu_s=0.35, mu_2=0.97, i0=0.69, phi_max=0.61, dilatancy=0.31, phi_form="bedload")
"""The paper's fit on turbulent bedload DEM data, I_dry in [1e-2, 3] (section 5.1)."""

JOP_CLASSICAL = Rheology(mu_s=0.38, mu_2=0.64, i0=0.279, phi_max=0.61, dilatancy=0.31, phi_form="linear")
"""The classical dry-granular parameters (Jop et al. 2006, Da Cruz et al. 2005 for a)."""
