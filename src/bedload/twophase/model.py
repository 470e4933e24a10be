"""Steady uniform Euler-Euler (two-phase continuum) bedload model: see docs/twophase.md.

Fluid phase: the shared :class:`bedload.fluid.FluidColumn` (paper eq. fluidXZ) on nodes z_0 = 0 ... z_n = h.
Solid phase (eqs. partXZ, partZZ), written with the solid volume above z as the independent variable,

    m(z) = integral_z^h phi dz'          (m = 0 at the top of the solid, m = V at z = 0),

so that the bed's solid volume per unit area V is conserved exactly by construction:

    dtau_p/dm = rho_p g sin(a) + f_x          f_x = K (u - v_p): streamwise drag per unit solid volume
    dP_p/dm   = (rho_p - rho_f) g cos(a) - f_z    f_z = K J / phi: drift (turbulent suspension) support
    mu = tau_p / P_p  ->  I = I_reg(mu)  ->  phi = phi(I),  gamma = I sqrt(P_p/rho_p) / d
    dz/dm = -1/phi,   dv_p/dm = -gamma/phi   with z(V) = 0 and v_p(V) = 0,

where K = (3/4) rho_f C_D |w| / d = beta / phi (finite when phi -> 0) and J = -nu_t dphi/dz is the drift
flux (u_d)_z phi. tau_p and P_p are integrated from the top (m = 0) down, z and v_p from the bottom up.
The drag and drift forces are taken piecewise constant in each fluid control volume (CV), with exactly the
values that the fluid column removes from the fluid, so that the mixture balance
S + R + tau_p = g sin(a) [rho_f (h - z) + (rho_p - rho_f) int_z^h phi] holds on every fluid face to
round-off at the fixed point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bedload.constants import GRAVITY
from bedload.errors import ConvergenceError, InputError
from bedload.fluid import FluidColumn
from bedload.laws.dimensionless import inertial_dry
from bedload.laws.drag import drag_coupling_coefficient, drag_speed_product
from bedload.laws.transport import einstein_number, transport_rate
from scipy.linalg import solve_banded

from bedload.twophase.rheology import (
    inertial_from_regularised_friction,
    regularised_friction,
    regularised_friction_slope,
)

__all__ = ["TwoPhaseSolution", "solve", "domain_height", "default_cells"]

PHI_FLOOR = 1e-12
"""phi used in the momentum balances of empty control volumes (keeps v_p defined there; negligible)."""


def domain_height(case) -> float:
    """h_EE = (mobile_layers + water_depth) d (m): no rough bottom in the continuum model, so the domain
    bottom z = 0 is the base of the mobile bed and holds V = layers d packing of solid per unit area."""
    return (case.channel.mobile_layers + case.channel.water_depth) * case.d


def default_cells(case) -> int:
    """Fluid cells: ``numerics.fluid_cells`` if set, else a spacing of d/10 (at least 40 cells)."""
    if case.numerics.fluid_cells:
        return int(case.numerics.fluid_cells)
    return max(int(round(domain_height(case) / (case.d / 10.0))), 40)


@dataclass
class TwoPhaseSolution:
    """A converged steady solution. Profiles on the fluid nodes ``z`` (m, from the base of the mobile bed).

    ``phi`` is the control-volume average of the solid fraction (so trapezoid(phi, z) = V exactly on the
    uniform grid), ``vx_p`` the solid-volume-weighted mean solid velocity in each control volume, ``vx_f``
    the fluid velocity; stresses (Pa) are interpolated from the faces to the nodes. ``solid`` holds the
    solid phase on its own fine grid in m (see :attr:`solid`).
    """

    z: np.ndarray
    phi: np.ndarray
    vx_p: np.ndarray
    vx_f: np.ndarray
    p_p: np.ndarray
    tau_p: np.ndarray
    mu: np.ndarray
    I_dry: np.ndarray
    shear_rate: np.ndarray
    reynolds_stress: np.ndarray
    viscous_stress: np.ndarray
    drift_velocity: np.ndarray
    qs: float
    qs_star: float
    shields: float
    residual: float
    iterations: int
    fluid_residual: float
    solid_residual: float
    mixture_residual: float
    solid_volume: float
    bed_surface: float
    water_depth_d: float
    z_faces: np.ndarray = field(repr=False)
    faces: dict = field(repr=False, default_factory=dict)
    solid: dict = field(repr=False, default_factory=dict)
    state: dict = field(repr=False, default_factory=dict)

    @property
    def height(self) -> float:
        return float(self.z[-1])


# ----------------------------------------------------------------------------------------------------
class _Problem:
    """Discrete problem data for one case (SI)."""

    def __init__(self, case, cells, suspension, fluid, m_points):
        c, p, f = case.channel, case.particles, case.fluid
        self.case = case
        self.d = case.d
        self.rho_p = p.density
        self.fluid_on = bool(fluid)
        self.rho_f = f.density if fluid else 0.0
        self.rho_ref = f.density
        self.nu_f = f.viscosity
        self.law = case.drag_law
        self.sin_a, self.cos_a = math.sin(c.slope), math.cos(c.slope)
        self.g = GRAVITY
        self.rheology = case.rheology.resolved()
        self.reg = case.rheology.regularisation
        self.suspension = bool(suspension) and self.fluid_on
        self.volume = case.derived().solid_volume_per_area
        self.h = domain_height(case)
        self.cells = int(cells) if cells else default_cells(case)
        if self.cells < 10:
            raise InputError(f"twophase: cells must be >= 10 (got {self.cells})")
        if self.volume >= self.rheology.phi_max * self.h:
            raise InputError("twophase: the bed (mobile_layers) does not fit below the free surface")
        self.column = FluidColumn.uniform(self.h, self.cells, rho_f=f.density, nu_f=f.viscosity,
                                          slope=c.slope, kappa=f.kappa, mixing_phi_max=f.mixing_phi_max)
        z = self.column.z
        self.z = z
        dz = np.diff(z)
        # control-volume edges of every node (node 0 included: [0, z_1/2]; node n: [z_{n-1/2}, h])
        self.edges = np.concatenate(([0.0], 0.5 * (z[1:] + z[:-1]), [self.h]))
        self.cv = np.diff(self.edges)
        self.dz = dz
        # solid grid in m: graded towards the top of the bed (m = 0), where the shear is
        s = np.linspace(0.0, 1.0, m_points + 1)
        self.m = self.volume * s**2
        self.weight = (self.rho_p - self.rho_f) * self.g * self.cos_a     # buoyant weight per solid volume
        self.streamwise = self.rho_p * self.g * self.sin_a
        # largest admissible inertial number: phi(I) > 0 (linear law) and finite
        i_max = self.rheology.max_inertial
        self.i_cap = 0.999 * i_max if np.isfinite(i_max) else 1e3
        self.mu_cap = float(regularised_friction(self.rheology, self.i_cap, self.reg))
        self.cap_slope = float(1.0 / regularised_friction_slope(self.rheology, self.i_cap, self.reg))

    # --- solid grid <-> fluid control volumes -----------------------------------------------------
    def bin(self, zm, vm):
        """Solid state on the m-grid -> (phi, v_p, m at CV edges) on the fluid nodes (exactly conservative)."""
        m = self.m
        # z(m) decreasing in m; m(z) piecewise linear between the solid points; 0 above the bed top
        m_edges = np.interp(self.edges, zm[::-1], m[::-1], left=self.volume, right=0.0)
        dm = -np.diff(m_edges)
        phi = dm / self.cv
        q = np.concatenate(([0.0], np.cumsum(0.5 * (vm[1:] + vm[:-1]) * np.diff(m))))  # int_0^m v dm
        q_edges = np.interp(m_edges, m, q)
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.where(dm > 1e-300, -np.diff(q_edges) / dm, 0.0)
        v_at = np.interp(self.z, zm[::-1], vm[::-1])
        v = np.where(dm > 1e-14 * self.volume, v, v_at)
        return phi, v, m_edges

    def drag_factor(self, phi, slip):
        """K = beta/phi = (3/4) rho_f C_D|w| / d (kg m^-3 s^-1 per unit phi)."""
        return 0.75 * self.rho_f / self.d * drag_speed_product(slip, self.d, self.nu_f, phi, self.law)

    def drift_flux(self, phi, u):
        """J = -nu_t dphi/dz at the nodes (m/s), nu_t from the column's own closure (R = rho_f nu_t du/dz)."""
        _, r = self.column.stresses(phi, u)
        grad = np.diff(u) / self.dz
        with np.errstate(invalid="ignore", divide="ignore"):
            nu_t = np.where(np.abs(grad) > 0, r / (self.rho_f * grad), 0.0)
        j_faces = -nu_t * np.diff(phi) / self.dz
        j = np.zeros_like(phi)
        j[1:-1] = 0.5 * (j_faces[1:] + j_faces[:-1])
        j[-1] = 0.0                                  # dphi/dz = 0 at the free surface
        return np.clip(j, 0.0, None), nu_t

    # --- one solid update -------------------------------------------------------------------------
    def solid_update(self, m_edges, fx_cv, fz_cv):
        """Integrate the solid phase for given per-CV forces. fx_cv, fz_cv: total streamwise drag and
        wall-normal drift support in each CV (N/m^2 per unit area, i.e. force density times CV width)."""
        m = self.m
        # cumulative forces from the top down, at the CV edges (edges ordered bottom -> top)
        cum_fx = np.concatenate((np.cumsum(fx_cv[::-1])[::-1], [0.0]))
        cum_fz = np.concatenate((np.cumsum(fz_cv[::-1])[::-1], [0.0]))
        me = m_edges[::-1]                              # increasing
        tau = self.streamwise * m + np.interp(m, me, cum_fx[::-1])
        pres = self.weight * m - np.interp(m, me, cum_fz[::-1])
        floor = 1e-3 * self.weight * m                  # the drift may carry at most 99.9 % of the weight
        clipped = bool(np.any(pres[1:] < floor[1:]))
        pres = np.maximum(pres, floor)
        with np.errstate(invalid="ignore", divide="ignore"):
            mu = tau / pres
        mu[0] = mu[1]
        capped = bool(np.any(mu >= self.mu_cap))
        mu = np.minimum(mu, self.mu_cap)
        inertial = inertial_from_regularised_friction(self.rheology, mu, self.reg)
        phi = self.rheology.phi(inertial)
        gamma = inertial * np.sqrt(pres / self.rho_p) / self.d
        inv = 1.0 / phi
        dm = np.diff(m)
        zm = np.concatenate((np.cumsum((0.5 * (inv[1:] + inv[:-1]) * dm)[::-1])[::-1], [0.0]))
        rate = gamma * inv
        vm = np.concatenate((np.cumsum((0.5 * (rate[1:] + rate[:-1]) * dm)[::-1])[::-1], [0.0]))
        return dict(z=zm, v=vm, tau=tau, p=pres, mu=mu, inertial=inertial, phi=phi, gamma=gamma,
                    capped=capped, clipped=clipped)



    # --- the coupled streamwise momentum balances for a given phi and P_p ---------------------------
    def shear_rate(self, tau, p):
        """gamma(tau, P) = I_reg^-1(tau/P) sqrt(P/rho_p)/d and d gamma/d tau, on faces with P > 0.
        Beyond mu_cap (phi(I) -> 0 for the linear law, I = i_cap for the bedload law) the inverse is
        continued linearly so that Newton iterates stay defined; a converged state there is refused."""
        mu = tau / p
        amu = np.abs(mu)
        base = inertial_from_regularised_friction(self.rheology, np.minimum(amu, self.mu_cap), self.reg)
        slope = 1.0 / regularised_friction_slope(self.rheology, base, self.reg)
        over = np.clip(amu - self.mu_cap, 0.0, None)
        inertial = base + over * self.cap_slope
        dinertial = np.where(amu >= self.mu_cap, self.cap_slope, slope)
        scale = np.sqrt(p / self.rho_p) / self.d
        return np.sign(mu) * inertial * scale, dinertial * scale / p, inertial

    def _system(self, phi, p_faces, ud, x, x_old, dt):
        """Residual and (3,3)-banded Newton matrix (minus the Jacobian) of the backward-Euler step dt
        (None: steady) for the unknowns x = (u_j, v_j, tau_{j+1/2}) interleaved per node j.
        Rows per node: fluid momentum (shared column), solid momentum, constitutive law on face j+1/2
        (v_{j+1} - v_j = dz gamma(tau, P)), or tau = 0 on unloaded faces and at the free surface."""
        n = self.z.size
        u, v, tau = x[0::3], x[1::3], x[2::3][:-1]
        u_old, v_old = x_old[0::3], x_old[1::3]
        rho_ref = self.rho_ref
        w = self.column.control_widths
        dz = self.dz
        phi_eff = np.maximum(phi, PHI_FLOOR)
        slip = np.hypot(u - v, ud)
        if self.fluid_on:
            beta = drag_coupling_coefficient(phi_eff, slip, self.d, self.rho_f, self.nu_f, self.law)
            beta_t = drag_coupling_coefficient(phi_eff, 2.0 * slip, self.d, self.rho_f, self.nu_f, self.law)
            beta[0] = beta_t[0] = 0.0
        else:
            beta = beta_t = np.zeros(n)
        # solid momentum (per rho_ref): tau_{j+1/2} - tau_{j-1/2} + (rho_p phi g sin a + beta (u - v)) w
        tau_full = np.concatenate((tau, [0.0]))
        res_s = (self.streamwise * phi_eff * w + beta * (u - v) * w + tau_full) / rho_ref
        res_s[1:] -= tau / rho_ref
        diag_s = beta_t * w / rho_ref
        if dt is not None:
            inertia = self.rho_p * phi_eff * w / (rho_ref * dt)
            res_s -= inertia * (v - v_old)
            diag_s = diag_s + inertia
        res_s[0] = -v[0]
        # constitutive rows on the faces
        loaded = p_faces > 0
        pp = np.where(loaded, p_faces, 1.0)
        gamma, dgamma, _ = self.shear_rate(tau, pp)
        res_c = np.where(loaded, (v[1:] - v[:-1] - dz * gamma) / dz, -tau / rho_ref)
        res_c = np.concatenate((res_c, [-0.0]))
        # assemble M = -dR/dx in LAPACK band storage ab[3 + i - j, j]
        N = 3 * n
        ab = np.zeros((7, N))
        def put(rows, cols, vals):
            ab[3 + rows - cols, cols] = vals
        jn = np.arange(n)
        # fluid rows
        if self.fluid_on:
            res_f, band = self.column._residual_and_system(u, u_old, dt, phi, beta, v, True)
            res_f = res_f * (self.rho_f / rho_ref)
            band = band * (self.rho_f / rho_ref)
            band[1, 1:] += (beta_t[1:] - beta[1:]) * w[1:] / rho_ref
            band[1, 0] = 1.0
            put(3 * jn, 3 * jn, band[1])
            put(3 * jn[:-1], 3 * jn[1:], band[0][1:])         # row j, col u_{j+1}
            put(3 * jn[1:], 3 * jn[:-1], band[2][:-1])        # row j+1, col u_j
            cpl = -beta_t * w / rho_ref
            cpl[0] = 0.0
            put(3 * jn, 3 * jn + 1, cpl)
        else:
            res_f = -u.copy()
            put(3 * jn, 3 * jn, np.ones(n))
            cpl = np.zeros(n)
        # solid rows: d/du_j, d/dv_j, d/dtau_{j+1/2} (=-1/rho_ref), d/dtau_{j-1/2} (=+1/rho_ref)
        put(3 * jn + 1, 3 * jn, cpl)
        diag_s = diag_s.copy()
        diag_s[0] = 1.0
        put(3 * jn + 1, 3 * jn + 1, diag_s)
        dtau_up = np.full(n, -1.0 / rho_ref)
        dtau_up[0] = 0.0
        put(3 * jn + 1, 3 * jn + 2, dtau_up)
        put(3 * jn[1:] + 1, 3 * jn[1:] - 1, np.full(n - 1, 1.0 / rho_ref))
        # constitutive rows (face j+1/2 row index 3j+2)
        jf = jn[:-1]
        put(3 * jf + 2, 3 * jf + 4, np.where(loaded, -1.0 / dz, 0.0))
        put(3 * jf + 2, 3 * jf + 1, np.where(loaded, 1.0 / dz, 0.0))
        put(3 * jf + 2, 3 * jf + 2, np.where(loaded, dgamma, 1.0 / rho_ref))
        put(np.array([3 * n - 1]), np.array([3 * n - 1]), np.array([1.0]))
        res = np.empty(N)
        res[0::3], res[1::3], res[2::3] = res_f, res_s, res_c
        return res, ab, beta, (res_f, res_s, res_c)

    def target_phi(self, m_edges, tau, p_faces):
        """phi(I_reg^-1(tau_p/P_p)) at the solid points, tau_p and P_p linear in m between the faces."""
        mf = m_edges[1:-1]
        loaded = (p_faces > 0) & (mf > 0)
        mf, tf, pf = mf[loaded][::-1], tau[loaded][::-1], p_faces[loaded][::-1]
        if mf.size == 0:
            return np.full(self.m.size, self.rheology.phi_max)
        mm = np.concatenate(([0.0], mf))
        t = np.interp(self.m, mm, np.concatenate(([0.0], tf)))
        p = np.interp(self.m, mm, np.concatenate(([0.0], pf)))
        with np.errstate(invalid="ignore", divide="ignore"):
            mu = np.where(self.m > mf[0], t / p, tf[0] / pf[0])
        mu = np.minimum(np.abs(mu), self.mu_cap)
        return self.rheology.phi(inertial_from_regularised_friction(self.rheology, mu, self.reg))

    @property
    def stress_scale(self) -> float:
        """g sin(a) (rho_f h + rho_p V) / rho_ref: the total shear stress at the bottom (m^2/s^2)."""
        return self.g * self.sin_a * (self.h * self.rho_f + self.rho_p * self.volume) / self.rho_ref

    def steady_residual(self, phi, p_faces, ud, x):
        res, _, beta, (res_f, res_s, res_c) = self._system(phi, p_faces, ud, x, x, None)
        sc = self.stress_scale
        vs = max(np.max(np.abs(x[1::3])), 1e-3) / self.d
        return float(np.max(np.abs(res_f)) / sc), float(np.max(np.abs(res_s)) / sc), \
            float(np.max(np.abs(res_c)) / vs), beta

    def step(self, phi, p_faces, ud, x_old, dt, tol=1e-11, max_iterations=60):
        """One backward-Euler pseudo-time step (dt None: steady) solved by Newton; None if it failed."""
        x = x_old.copy()
        sc = self.stress_scale
        for it in range(max_iterations):
            res, ab, _, (rf, rs, rc) = self._system(phi, p_faces, ud, x, x_old, dt)
            vs = max(np.max(np.abs(x[1::3])), 1e-3) / self.d
            norm = max(np.max(np.abs(rf)) / sc, np.max(np.abs(rs)) / sc, np.max(np.abs(rc)) / vs)
            if not np.isfinite(norm):
                return None
            if norm < tol:
                return x
            try:
                delta = solve_banded((3, 3), ab, res)
            except (ValueError, np.linalg.LinAlgError):
                return None
            if not np.all(np.isfinite(delta)):
                return None
            x = x + delta
        return None

    # --- forces on the grains of each control volume -------------------------------------------------
    def grain_forces(self, phi, u, v, beta, ud):
        """(fx_cv, fz_cv): streamwise drag and wall-normal drift support on the solid of each CV (Pa)."""
        w = self.column.control_widths
        fx = beta * (u - v) * w
        if self.suspension:
            with np.errstate(invalid="ignore", divide="ignore"):
                k = np.where(phi > 0, beta / np.maximum(phi, PHI_FLOOR), 0.0)
            fz = k * ud * phi * w
        else:
            fz = np.zeros_like(phi)
        return fx, fz

    def pressure_faces(self, m_edges, fz_cv):
        """P_p on the fluid faces from the weight of the solid above minus the drift support (Pa)."""
        cum_fz = np.concatenate((np.cumsum(fz_cv[::-1])[::-1], [0.0]))
        p = self.weight * m_edges - cum_fz
        p = np.maximum(p, 1e-3 * self.weight * m_edges)
        return p[1:-1]


def solve(case, cells: int | None = None, suspension: bool = True, fluid: bool = True, *,
          tol: float = 1e-9, max_iterations: int = 3000, relaxation: float = 0.5,
          m_points: int = 400, growth: float = 1.3, initial: TwoPhaseSolution | None = None, verbose=False) -> TwoPhaseSolution:
    """Steady uniform EE solution of ``case`` (see the module docstring and docs/twophase.md)."""
    prob = _Problem(case, cells, suspension, fluid, m_points)
    m = prob.m
    n = prob.z.size
    phi_max = prob.rheology.phi_max
    if initial is not None and initial.state.get("phim") is not None and initial.state["phim"].size == m.size \
            and initial.z.size == n:
        phim = initial.state["phim"].copy()
        x = initial.state["x"].copy()
        dt = initial.state.get("dt", None)
    else:
        phim = np.full(m.size, phi_max * 0.98)
        x = np.zeros(3 * n)
        dt = None
    if dt is None:
        dt = 0.01 * math.sqrt(prob.h / (prob.g * prob.sin_a))
    ud = np.zeros(n)
    fz = np.zeros(n)
    zf = 0.5 * (prob.z[1:] + prob.z[:-1])
    residual = np.inf
    dm = np.diff(m)
    res_prev = None
    for it in range(1, max_iterations + 1):
        inv = 1.0 / phim
        zm = np.concatenate((np.cumsum((0.5 * (inv[1:] + inv[:-1]) * dm)[::-1])[::-1], [0.0]))
        phi, _, m_edges = prob.bin(zm, np.zeros_like(zm))
        p_faces = prob.pressure_faces(m_edges, fz)
        for _ in range(30):
            new = prob.step(phi, p_faces, ud, x, dt)
            if new is not None:
                break
            dt *= 0.25
        else:
            raise ConvergenceError(f"twophase: pseudo-time step failed even at dt = {dt:.2e} s")
        x = new
        u, v = x[0::3], x[1::3]
        res_f, res_s, res_c, beta = prob.steady_residual(phi, p_faces, ud, x)
        # target phi(m) = phi(I(mu)) with mu = tau_p / P_p interpolated in m between the fluid faces
        target = prob.target_phi(m_edges, x[2::3][:-1], p_faces)
        change = target - phim
        # residual of the solid distribution: change of the bed-height map z(m) it implies (relative to
        # the bed height), an integral measure that is insensitive to a vanishing mass at the very top
        inv_t = 1.0 / np.maximum(target, 1e-12)
        z_t = np.concatenate((np.cumsum((0.5 * (inv_t[1:] + inv_t[:-1]) * dm)[::-1])[::-1], [0.0]))
        res_phi = float(np.max(np.abs(z_t - zm)) / zm[0])
        if prob.suspension:
            j, _ = prob.drift_flux(phi, u)
            with np.errstate(invalid="ignore", divide="ignore"):
                ud_new = np.where(phi > 0, j / np.maximum(phi, PHI_FLOOR), 0.0)
            res_ud = float(np.max(np.abs(ud_new - ud)) / max(np.max(np.abs(v)), 1e-3))
            ud = ud + relaxation * (ud_new - ud)
            _, fz = prob.grain_forces(phi, u, v, beta, ud)
        else:
            res_ud = 0.0
        residual = max(res_f, res_s, res_c, res_phi, res_ud)
        if verbose and it % 50 == 0:
            k = int(np.argmax(np.abs(change)))
            print("   ", k, f"z/d {zm[k]/prob.d:.3f} phim {phim[k]:.3f} tgt {target[k]:.3f} ztop {zm[0]/prob.d:.3f}",
                  np.round(phim[:k+3], 3), np.round(target[:k+3], 3))
        if verbose and (it < 20 or it % 50 == 0):
            print(it, f"{residual:.2e} f {res_f:.2e} s {res_s:.2e} c {res_c:.2e} phi {res_phi:.2e} ud {res_ud:.2e} dt {dt:.2e}")
        if residual < tol:
            break
        phim = np.clip(phim + relaxation * change, 1e-6, phi_max)
        dt *= growth
    else:
        raise ConvergenceError(f"twophase: no convergence in {max_iterations} iterations "
                               f"(relative residual {residual:.3e} > {tol:.1e})")
    return _finish(prob, x, zm, phim, phi, p_faces, ud, beta, it, residual, dt)


def _finish(prob, x, zm, phim, phi, p_faces, ud, beta, iterations, residual, dt) -> TwoPhaseSolution:
    """Package the converged state; refuse it if it relies on the continuation beyond mu_cap."""
    u, v, tau = x[0::3], x[1::3], x[2::3][:-1]
    loaded = p_faces > 0
    pp = np.where(loaded, p_faces, 1.0)
    _, _, inertial_c = prob.shear_rate(tau, pp)
    if np.any(loaded & (inertial_c > prob.i_cap * (1.0 + 1e-9))):
        if np.isfinite(prob.rheology.max_inertial):
            raise ConvergenceError(
                "twophase: no steady state with a dilute top for this rheology: the linear phi(I) = phi_max - a I "
                f"vanishes at I = phi_max/a = {prob.rheology.max_inertial:.3g} while the granular pressure is "
                "still positive, and the stress ratio tau_p/P_p needed to carry the fluid shear exceeds "
                f"mu(phi_max/a) = {prob.mu_cap:.3f}; use the bedload phi(I) (preset = \"bedload\")")
        raise ConvergenceError(f"twophase: the inertial number exceeds {prob.i_cap:.0e} (mu -> mu_2): no steady "
                               "bedload state (the grains would be carried into suspension)")
    if zm[0] > prob.h * (1.0 - 1e-12):
        raise ConvergenceError("twophase: the solid phase reaches the free surface: no steady bedload state")
    res_f, res_s, res_c, beta = prob.steady_residual(phi, p_faces, ud, x)
    column = prob.column
    if prob.fluid_on:
        visc, reyn = column.stresses(phi, u)
    else:
        visc = reyn = np.zeros(prob.z.size - 1)
    zf = 0.5 * (prob.z[1:] + prob.z[:-1])
    # mixture balance on the faces: S + R + tau_p = g sin a [rho_f (h - z) + (rho_p - rho_f) int_z^h phi]
    m_faces = np.interp(zf, zm[::-1], prob.m[::-1], left=prob.volume, right=0.0)
    rhs = prob.g * prob.sin_a * (prob.rho_f * (prob.h - zf) + (prob.rho_p - prob.rho_f) * m_faces)
    mix = float(np.max(np.abs(visc + reyn + tau - rhs)) / (prob.stress_scale * prob.rho_ref))
    to_nodes = lambda f: np.interp(prob.z, zf, f)  # noqa: E731
    with np.errstate(invalid="ignore", divide="ignore"):
        mu_f = np.where(loaded, tau / pp, np.nan)
        i_f = np.where(loaded, inertial_dry(np.diff(v) / prob.dz, prob.d, prob.rho_p, pp), np.nan)
    rho_f = prob.case.fluid.density
    qs = transport_rate(prob.z, phi, v)
    qs_star = float(einstein_number(qs, prob.d, prob.rho_p, rho_f))
    shields = float(np.max(reyn) / ((prob.rho_p - rho_f) * prob.g * prob.d)) if prob.fluid_on else 0.0
    grad = np.diff(v) / prob.dz
    return TwoPhaseSolution(
        z=prob.z.copy(), phi=phi, vx_p=v.copy(), vx_f=u.copy(), p_p=to_nodes(p_faces), tau_p=to_nodes(tau),
        mu=to_nodes(np.nan_to_num(mu_f, nan=0.0)), I_dry=to_nodes(np.nan_to_num(i_f, nan=0.0)),
        shear_rate=to_nodes(grad), reynolds_stress=to_nodes(reyn), viscous_stress=to_nodes(visc),
        drift_velocity=ud.copy(), qs=qs, qs_star=qs_star, shields=shields,
        residual=float(max(residual, res_f, res_s, res_c)), iterations=iterations, fluid_residual=res_f,
        solid_residual=max(res_s, res_c), mixture_residual=mix, solid_volume=float(np.trapezoid(phi, prob.z)),
        bed_surface=float(zm[0]), water_depth_d=prob.case.channel.water_depth, z_faces=zf,
        faces=dict(tau_p=tau, p_p=p_faces, mu=mu_f, I_dry=i_f, reynolds_stress=reyn, viscous_stress=visc,
                   shear_rate=grad),
        solid=dict(m=prob.m.copy(), z=zm.copy(), phi=phim.copy()),
        state=dict(x=x.copy(), phim=phim.copy(), dt=dt, cells=prob.cells),
    )
