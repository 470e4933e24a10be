"""The volume-averaged 1D turbulent fluid column (paper eqs. fluidXZ, viscousStressTensorClosure,
ReynoldsStressTensorClosure, mixingLength).

    rho_f (1-phi) du/dt = d/dz[ rho_f ((1-phi) nu_f + nu_t) du/dz ] + rho_f (1-phi) g sin(a) - beta (u - v_p)

with nu_t = (1-phi) l_m^2 |du/dz| and the Li & Sawamoto (1995) mixing length
l_m(z) = kappa * integral_0^z (phi_max - min(Phi, phi_max))/phi_max dz', Phi the packing envelope of phi
from the top (see :func:`mixing_length`). The drag density of the particle
phase is written implicitly as beta(z) (u - v_p(z)); beta and v_p are inputs (the EL model averages them
over the particles, the EE model computes them from its solid phase).

Discretisation: finite volumes on nodes z_0 = 0 < z_1 < ... < z_n = h (any spacing). Node 0 carries the
no-slip condition u(0) = 0; node n owns the half cell [z_{n-1/2}, h] and the free-surface condition
du/dz(h) = 0 is a zero flux there. Fluxes (stresses) live on faces z_{j+1/2}. Time: backward Euler.
The mixing-length flux c |G| G (G = du/dz) is linearised either by lagging |G| (Picard) or with its exact
tangent 2 c |G*| (Newton); the latter converges in a few iterations even for huge time steps.

Conservation: summing the discrete equations telescopes the fluxes, so in steady clear water
S_xz + R_xz = rho_f g sin(a) (h - z) holds on every face to round-off, and the drag removed from the fluid is
exactly sum_j beta_j (u_j - v_j) w_j (w_j the control-volume width), which the coupling hands to the particles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_banded

from bedload.constants import GRAVITY, VON_KARMAN
from bedload.errors import ConvergenceError, InputError


def packing_envelope(phi):
    """The monotone envelope of phi taken from the top: Phi(z) = max_{z' >= z} phi(z') (nodes from bottom up).

    It is the densest packing found at or above each level. It is continuous in phi (changing one node by
    delta changes Phi by at most delta) and equals phi wherever phi decreases upward, as it does in a
    time-averaged bed and in the EE model's profiles.
    """
    phi = np.asarray(phi, dtype=float)
    return np.maximum.accumulate(phi[::-1])[::-1]


def mixing_length(z, phi, phi_max=0.61, kappa=VON_KARMAN):
    """Mixing length l_m at the nodes z (m) (paper eq. mixingLength, after Li & Sawamoto 1995), phi at the
    nodes (trapezoidal integral):

        l_m(z) = kappa * integral_0^z (phi_max - min(Phi, phi_max)) / phi_max dz',   Phi = packing_envelope(phi)

    The paper builds l_m so that "the turbulence is completely damped inside the granular bed". A DEM bed
    is layered: its slice fractions scatter by +-0.02-0.05 about the packing from one layer to the next,
    so the integral of the raw phi (clipped at phi_max) collects the deficits of the loose layers and lets
    turbulence into a packed bed. With the envelope, every level below the highest one that reaches
    phi_max counts as packed (YADE's HydroForceEngine rule, ilm = 2), and above it the damping follows the
    densest packing above, so l_m is a continuous function of phi (no switch when one node crosses
    phi_max) and is unchanged for profiles that decrease upward (clear water, the EE model).
    """
    damping = (phi_max - np.minimum(packing_envelope(phi), phi_max)) / phi_max
    increments = 0.5 * (damping[1:] + damping[:-1]) * np.diff(z)
    return kappa * np.concatenate(([0.0], np.cumsum(increments)))


@dataclass
class ColumnState:
    """What the solver returns after a step or a steady solve."""

    u: np.ndarray                 # fluid velocity at the nodes (m/s)
    viscous_stress: np.ndarray    # S_xz at the faces (Pa)
    reynolds_stress: np.ndarray   # R_xz at the faces (Pa)
    iterations: int = 0
    residual: float = 0.0


@dataclass
class FluidColumn:
    """A 1D fluid column on the nodes ``z`` (m) with its current velocity ``u`` (m/s).

    Parameters are SI: rho_f (kg/m3), nu_f (m2/s), slope alpha (rad), g (m/s2).
    """

    z: np.ndarray
    rho_f: float = 1000.0
    nu_f: float = 1e-6
    slope: float = 0.05
    kappa: float = VON_KARMAN
    mixing_phi_max: float = 0.61
    g: float = GRAVITY
    u: np.ndarray = field(default=None)

    def __post_init__(self):
        self.z = np.asarray(self.z, dtype=float)
        if self.z.ndim != 1 or self.z.size < 3 or self.z[0] != 0.0 or np.any(np.diff(self.z) <= 0):
            raise InputError("fluid grid: z must start at 0 and increase strictly, with at least 3 nodes")
        if self.u is None:
            self.u = np.zeros_like(self.z)
        self.u = np.asarray(self.u, dtype=float).copy()
        zf = self.z_faces
        self._dz = np.diff(self.z)                                   # node spacing, per face
        self._width = np.diff(np.concatenate(([0.0], zf, [self.z[-1]])))  # control-volume widths per node
        self._width[0] = 0.0                                         # node 0 is Dirichlet

    @classmethod
    def uniform(cls, height, cells, **kwargs) -> "FluidColumn":
        """A column of ``cells`` equal cells from 0 to ``height`` (m)."""
        if cells < 2:
            raise InputError(f"fluid grid: cells must be >= 2 (got {cells})")
        return cls(np.linspace(0.0, height, cells + 1), **kwargs)

    @classmethod
    def from_case(cls, case, cells: int | None = None) -> "FluidColumn":
        """The column of a :class:`bedload.case.Case`: 0 to its free surface, spacing d/10 by default."""
        h = case.free_surface
        n = cells or case.numerics.fluid_cells or max(int(round(h / (case.d / 10.0))), 10)
        f = case.fluid
        return cls.uniform(h, n, rho_f=f.density, nu_f=f.viscosity, slope=case.channel.slope,
                           kappa=f.kappa, mixing_phi_max=f.mixing_phi_max)

    # --- geometry --------------------------------------------------------------------------------
    @property
    def height(self) -> float:
        return float(self.z[-1])

    @property
    def z_faces(self) -> np.ndarray:
        """Face elevations z_{j+1/2} (m), where the stresses live."""
        return 0.5 * (self.z[1:] + self.z[:-1])

    @property
    def control_widths(self) -> np.ndarray:
        """Control-volume width of each node (m); 0 for the no-slip node."""
        return self._width.copy()

    # --- closures ------------------------------------------------------------------------------
    def _profiles(self, phi, beta, vp):
        n = self.z.size
        def at_nodes(value, name):
            arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
            if not np.all(np.isfinite(arr)):
                raise InputError(f"fluid column: {name} has non-finite values")
            return arr
        phi, beta, vp = at_nodes(phi, "phi"), at_nodes(beta, "beta"), at_nodes(vp, "v_p")
        if np.any(phi < 0) or np.any(phi >= 1):
            raise InputError("fluid column: phi must lie in [0, 1)")
        if np.any(beta < 0):
            raise InputError("fluid column: beta must be >= 0")
        return phi, beta, vp

    def mixing_length(self, phi) -> np.ndarray:
        """l_m at the nodes (m) for the solid fraction ``phi`` at the nodes (:func:`mixing_length`)."""
        return mixing_length(self.z, phi, self.mixing_phi_max, self.kappa)

    def _face_coefficients(self, phi, lm=None):
        """(1-phi) nu_f and the mixing-length factor c = (1-phi) l_m^2 on the faces (``lm``: l_m at the
        nodes, default from ``phi``; with ``lm`` given, leading batch axes are allowed)."""
        phi_f = 0.5 * (phi[..., 1:] + phi[..., :-1])
        lm = self.mixing_length(phi) if lm is None else lm
        lm_f = 0.5 * (lm[..., 1:] + lm[..., :-1])
        return (1.0 - phi_f) * self.nu_f, (1.0 - phi_f) * lm_f**2

    def stresses(self, phi=0.0, u=None) -> tuple[np.ndarray, np.ndarray]:
        """(S_xz, R_xz) on the faces (Pa) for the velocity ``u`` (default: current)."""
        u = self.u if u is None else u
        phi = self._profiles(phi, 0.0, 0.0)[0]
        visc, mix = self._face_coefficients(phi)
        grad = np.diff(u) / self._dz
        return self.rho_f * visc * grad, self.rho_f * mix * np.abs(grad) * grad

    def shields_number(self, rho_p, d, phi=0.0) -> float:
        """theta = max_z R_xz / ((rho_p - rho_f) g d) (paper table 2 caption)."""
        return float(np.max(self.stresses(phi)[1]) / ((rho_p - self.rho_f) * self.g * d))

    # --- the implicit step -----------------------------------------------------------------------
    def residual_and_jacobian(self, u, u_old, dt, phi, beta, vp, newton, mixing=None):
        """Residual of the discrete equations at ``u`` (m^2/s^2 per node: momentum per unit mass and area)
        and the banded (1,1) matrix in ``solve_banded`` layout: the exact tangent (``newton=True``) or the
        lagged Picard operator. ``dt=None`` gives the steady equations. The EE model assembles its coupled
        Newton system from these rows. ``mixing``: l_m at the nodes (m), to hold it fixed while phi varies
        (the EE drift solver's finite-difference Jacobian); default from ``phi``."""
        n = self.z.size
        w = self._width
        visc, mix = self._face_coefficients(phi, mixing)
        grad = np.diff(u) / self._dz
        residual = self.residual(u, u_old, dt, phi, beta, vp, mixing)
        # tangent of the face flux with respect to grad
        k = visc + (2.0 if newton else 1.0) * mix * np.abs(grad)
        coeff = k / self._dz
        diag = (beta / self.rho_f) * w + (0.0 if dt is None else (1.0 - phi) * w / dt)
        diag = diag.copy()
        diag[:-1] += coeff
        diag[1:] += coeff
        upper = np.zeros(n)
        lower = np.zeros(n)
        upper[1:] = -coeff                                         # d(row j)/d(u_{j+1})
        lower[:-1] = -coeff                                        # d(row j+1)/d(u_j)
        diag[0], upper[1] = 1.0, 0.0
        return residual, np.vstack((upper, diag, lower))

    def residual(self, u, u_old, dt, phi, beta, vp, mixing=None):
        """The residual of :meth:`residual_and_jacobian` alone; with ``mixing`` given, the arrays may carry
        leading batch axes (the nodes last), e.g. the perturbed states of a finite-difference Jacobian."""
        w = self._width
        visc, mix = self._face_coefficients(phi, mixing)
        grad = np.diff(u, axis=-1) / self._dz
        flux = visc * grad + mix * np.abs(grad) * grad             # (S + R)/rho_f on the faces
        slope_force = (1.0 - phi) * self.g * np.sin(self.slope) * w
        drag = beta / self.rho_f * (u - vp) * w
        inertia = 0.0 if dt is None else (1.0 - phi) * w * (u - u_old) / dt
        residual = -inertia + slope_force - drag + np.zeros(np.shape(u))
        residual[..., :-1] += flux
        residual[..., 1:] -= flux
        residual[..., 0] = -u[..., 0]                              # no slip
        return residual

    def _iterate(self, dt, phi, beta, vp, newton, max_iterations, tol):
        u_old = self.u
        u = self.u.copy()
        scale = self.g * np.sin(self.slope) * self.height        # (S+R)/rho_f scale at the bed
        res_norm = np.inf
        for it in range(1, max_iterations + 1):
            residual, matrix = self.residual_and_jacobian(u, u_old, dt, phi, beta, vp, newton)
            if not newton:
                # Picard: the matrix is the lagged operator itself, solve for u directly
                rhs = matrix_times(matrix, u) + residual
                u_new = solve_banded((1, 1), matrix, rhs)
            else:
                u_new = u + solve_banded((1, 1), matrix, residual)
            u = u_new
            res_norm = float(np.max(np.abs(self.residual_and_jacobian(u, u_old, dt, phi, beta, vp, newton)[0]))
                             / scale)
            if res_norm < tol:
                return u, it, res_norm
        return u, max_iterations, res_norm

    def step(self, dt, phi=0.0, beta=0.0, vp=0.0, newton=True, iterations=1, tol=1e-12) -> ColumnState:
        """Advance by ``dt`` (s) with backward Euler; ``iterations`` linearisations per step (1 = linearly
        implicit with the closures taken at the start of the step, enough for small coupling steps)."""
        if not dt > 0:
            raise InputError(f"fluid column: dt must be > 0 (got {dt})")
        phi, beta, vp = self._profiles(phi, beta, vp)
        u, its, res = self._iterate(dt, phi, beta, vp, newton, iterations, tol)
        self.u = u
        s, r = self.stresses(phi)
        return ColumnState(u.copy(), s, r, its, res)

    def steady(self, phi=0.0, beta=0.0, vp=0.0, tol=1e-10, max_iterations=200, dt0=None) -> ColumnState:
        """The steady state for fixed phi, beta, v_p, by Newton on the steady equations with pseudo-time
        continuation (a backward-Euler step dt that grows tenfold per converged iterate, then dt = inf).

        Raises :class:`ConvergenceError` with the residual if it does not converge.
        The residual is the momentum imbalance of the worst control volume divided by g sin(a) h.
        """
        phi, beta, vp = self._profiles(phi, beta, vp)
        scale = self.g * np.sin(self.slope) * self.height
        dt = dt0 if dt0 is not None else 0.1 * self.height / np.sqrt(scale)   # ~0.1 of a large-eddy time
        res = np.inf
        for it in range(1, max_iterations + 1):
            step_dt = None if dt > 1e12 else dt
            u, _, _ = self._iterate(step_dt, phi, beta, vp, True, 1, np.inf)
            if not np.all(np.isfinite(u)):
                raise ConvergenceError("fluid column: steady solve diverged (non-finite velocity)")
            self.u = u
            res = float(np.max(np.abs(self.residual_and_jacobian(u, u, None, phi, beta, vp, True)[0])) / scale)
            if res < tol:
                s, r = self.stresses(phi)
                return ColumnState(u.copy(), s, r, it, res)
            dt *= 10.0
        raise ConvergenceError(f"fluid column: steady solve did not converge in {max_iterations} iterations "
                               f"(relative residual {res:.3e} > {tol:.1e})")

    def drag_exchange(self, beta, vp, u=None) -> float:
        """Total streamwise force per unit bed area the fluid gives the particles, sum beta (u - v) w (Pa)."""
        u = self.u if u is None else u
        _, beta, vp = self._profiles(0.0, beta, vp)
        return float(np.sum(beta * (u - vp) * self._width))

    def interpolate(self, z_points, values=None) -> np.ndarray:
        """Linear interpolation of nodal ``values`` (default u) at ``z_points`` (m), clamped to [0, h]."""
        values = self.u if values is None else values
        return np.interp(np.clip(z_points, 0.0, self.height), self.z, values)


def matrix_times(banded, x):
    """Product of a (1,1)-banded matrix in solve_banded layout with x."""
    upper, diag, lower = banded
    y = diag * x
    y[:-1] += upper[1:] * x[1:]
    y[1:] += lower[:-1] * x[:-1]
    return y
