"""The Euler-Euler model with the drift velocity, solved as the paper does: phi on the fluid grid, every
unknown updated together, pseudo-time (backward Euler) marching to the steady state (docs/twophase.md).

STATUS (issue 12, work in progress): not wired into :func:`bedload.twophase.model.solve`. The residual,
the coloured Jacobian (checked against column-by-column differences) and the exact solid-volume
conservation work; the march does not yet reach the steady state for r2d6s2 from the bedload-only start:
the top faces (the dilute tail under the free surface, where nu_t -> 0 and tau_p -> 0) take Newton
updates of ln tau_p and ln I of 1e2-1e4 even at dt = 1e-3 s, so the scaled step makes no progress.
See "The drift (turbulent suspension) term" in docs/twophase.md for the diagnosis and what to try.

Grid: the fluid nodes z_0 = 0 ... z_n = h of :class:`bedload.fluid.FluidColumn` (spacing dz, control widths
w_j) and the faces z_{j+1/2}. Unknowns (all solved together by Newton):

    nodes j:  u_j (fluid velocity, m/s), v_j (solid velocity, m/s), l_j (mixing length, m)
    faces:    t_{j+1/2} = ln tau_p (solid shear stress tau_p in Pa), s_{j+1/2} = ln I (inertial number)

The solid state lives on the faces as the log of the inertial number: phi = phi(I) (eq. phiIModif) is
smooth in s from the packed bed (I ~ 1e-7, phi -> phi_max) to the dilute tail, where ln phi ~ -s (the
log-variable of the tail, down to phi ~ 1e-20 near the free surface), and P_p = tau_p / mu_reg(I) (the
granular pressure from the rheology, eq. muIeq). Node values phi_j are the means of the two adjacent faces,
so sum_j w_j phi_j = sum_f dz phi_f exactly.

Equations (per rho_f, m^2/s^2, except where said):
    fluid x (eq. fluidXZ): the FluidColumn discretisation with l_m from the nodes l_j and
        (1-phi) w du/dt in pseudo-time;
    solid x (eq. partXZ): tau_{j+1/2} - tau_{j-1/2} + [rho_p phi_j g sin a + beta_j (u_j - v_j)] w_j = rho_p phi_j w_j dv/dt;
    mixing length (eq. mixingLength): l_j - l_{j-1} = kappa dz (D_{j-1} + D_j)/2, D = (phi_m - min(phi, phi_m))/phi_m
        (the lead's packing envelope equals this for the monotone EE profiles; checked after convergence);
    rheology on the faces: d (v_{j+1} - v_j)/dz sqrt(rho_p/P_p) = I   (eq. Ieq, as a relative error of I);
    solid mass on the faces (the paper's transient route): dz dphi_f/dt + Q_{j+1} - Q_j = 0 with the
        wall-normal solid flux at the nodes Q = phi w_p = M F, Q_0 = Q_n = 0, where F is the wall-normal
        force imbalance of eq. partZZ with the drift velocity (u_d)_z = -(nu_t/phi) dphi/dz in the drag,

            F = -dP_p/dz - (rho_p - rho_f) phi g cos a - K nu_t dphi/dz     (N/m^3),   K = beta/phi,

        and M = (1 - phi)/K the mobility (the relative wall-normal velocity that the drag gives to F);
        the last of these rows is replaced by the solid volume sum_f dz phi_f = V (the sum of the rows
        conserves it exactly, so this is the same system and it fixes V in the steady limit).

At the steady state F = 0 at every interior node: dP_p/dz = -(rho_p - rho_f) phi g cos a - K nu_t dphi/dz,
which in the dilute limit (P_p negligible) is the Rouse balance nu_t dphi/dz = -w_s phi.
The Jacobian is taken by finite differences with a colouring of the 5-block band (25 residual evaluations)
and the solve is a sparse LU. The fast path is Newton on the steady system from the given initial state;
if it fails, pseudo-transient continuation (one Newton step per backward-Euler step, the step grown as the
steady residual falls, cut on failure) marches to the steady state from the same start.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from bedload.errors import ConvergenceError, InputError
from bedload.laws.drag import drag_speed_product, settling_velocity
from bedload.twophase.rheology import inertial_from_regularised_friction, regularised_friction

NB = 5                     # unknowns per block: u, v, l, tau, s
S_MAX = 60.0               # ln I cap (phi ~ 1e-26 phi_max): the tail near the free surface
S_MIN = -60.0


class CoupledProblem:
    """The discrete system above for one case (``prob`` is the model's :class:`_Problem`, for the data)."""

    def __init__(self, prob):
        if prob.rheology.phi_form != "bedload":
            raise InputError("twophase: the drift-velocity model needs the bedload phi(I) = phi_max/(1 + b I) "
                             "(rheology preset = \"bedload\")")
        self.p = prob
        c = prob.column
        self.z = prob.z
        self.n = prob.z.size - 1                 # cells = faces
        self.dz = float(prob.dz[0])
        self.w = c.control_widths
        self.kappa = c.kappa
        self.phi_mix = c.mixing_phi_max
        self.rho_f = prob.rho_ref
        self.delta_rho_g = (prob.rho_p - prob.rho_ref) * prob.g * prob.cos_a
        self.ws = float(settling_velocity(prob.d, prob.rho_p, prob.rho_ref, prob.nu_f, g=prob.g * prob.cos_a,
                                          law=prob.law))
        self._pattern()

    # --- unpacking -----------------------------------------------------------------------------------
    def fields(self, x):
        X = x.reshape(-1, NB)
        u, v, l = X[:, 0], X[:, 1], X[:, 2]
        tau, s = np.exp(np.clip(X[:-1, 3], -200.0, 50.0)), X[:-1, 4]
        return u, v, l, tau, s

    def phi_faces(self, s):
        r = self.p.rheology
        return r.phi_max / (1.0 + r.dilatancy * np.exp(s))

    def nodes(self, phi_f):
        return np.concatenate(([phi_f[0]], 0.5 * (phi_f[1:] + phi_f[:-1]), [phi_f[-1]]))

    def closures(self, x):
        """Everything the rows need, as a dict (SI)."""
        p = self.p
        u, v, l, tau, s = self.fields(x)
        s = np.clip(s, S_MIN, S_MAX)
        inertial = np.exp(s)
        phi_f = self.phi_faces(s)
        phin = self.nodes(phi_f)
        mu = regularised_friction(p.rheology, inertial, p.reg)
        pres = tau / mu
        grad = np.diff(u) / self.dz
        phinf = 0.5 * (phin[1:] + phin[:-1])
        lf = 0.5 * (l[1:] + l[:-1])
        mix = (1.0 - phinf) * lf**2
        nut_f = mix * np.abs(grad)
        nut = np.concatenate(([nut_f[0]], 0.5 * (nut_f[1:] + nut_f[:-1]), [nut_f[-1]]))
        dphi = np.zeros(self.n + 1)
        dphi[1:-1] = np.diff(phi_f) / self.dz
        ud = np.zeros(self.n + 1)
        ud[1:-1] = -nut[1:-1] * dphi[1:-1] / phin[1:-1]
        slip = np.hypot(u - v, ud)
        k = 0.75 * self.rho_f / p.d * drag_speed_product(slip, p.d, p.nu_f, phin, p.law)   # beta/phi
        beta = phin * k
        beta[0] = 0.0
        flux = (1.0 - phinf) * p.nu_f * grad + mix * np.abs(grad) * grad
        return dict(u=u, v=v, l=l, tau=tau, s=s, I=inertial, phi_f=phi_f, phi=phin, mu=mu, P=pres, grad=grad,
                    nut_f=nut_f, nut=nut, dphi=dphi, ud=ud, K=k, beta=beta, flux=flux)

    def wall_normal_force(self, c):
        """F at the interior nodes (N/m^3): -dP/dz - (rho_p - rho_f) g cos a phi - K nu_t dphi/dz."""
        return (-np.diff(c["P"]) / self.dz - self.delta_rho_g * c["phi"][1:-1]
                - c["K"][1:-1] * c["nut"][1:-1] * c["dphi"][1:-1])

    def residual(self, x, x_old=None, dt=None):
        p = self.p
        c = self.closures(x)
        n, w, dz = self.n, self.w, self.dz
        u, v, l, tau = c["u"], c["v"], c["l"], c["tau"]
        phin, beta = c["phi"], c["beta"]
        R = np.zeros((n + 1, NB))
        # fluid x (eq. fluidXZ), per rho_f
        ru = (1.0 - phin) * p.g * p.sin_a * w - beta / self.rho_f * (u - v) * w
        ru[:-1] += c["flux"]
        ru[1:] -= c["flux"]
        # solid x (eq. partXZ), per rho_f
        tau_full = np.concatenate((tau, [0.0]))
        rv = (p.streamwise * phin * w + beta * (u - v) * w + tau_full) / self.rho_f
        rv[1:] -= tau / self.rho_f
        if dt is not None:
            uo, vo, _, _, so = self.fields(x_old)
            ru -= (1.0 - phin) * w * (u - uo) / dt
            rv -= p.rho_p * phin * w * (v - vo) / (self.rho_f * dt)
        ru[0] = -u[0]
        rv[0] = -v[0]
        # mixing length (eq. mixingLength)
        damp = (self.phi_mix - np.minimum(phin, self.phi_mix)) / self.phi_mix
        rl = np.empty(n + 1)
        rl[0] = -l[0]
        rl[1:] = -(l[1:] - l[:-1]) + self.kappa * dz * 0.5 * (damp[1:] + damp[:-1])
        # rheology on the faces (eq. Ieq) in relative form: I_discrete / I - 1 = 0, I_discrete = d gamma sqrt(rho_p/P)
        # (dimensionless, equally conditioned in the creeping bed, I ~ 1e-7, and in the dilute tail, I ~ 1e10)
        rc = np.diff(v) / dz * p.d * np.sqrt(p.rho_p / c["P"]) / c["I"] - 1.0
        # solid mass on the faces with the wall-normal flux Q = (1 - phi)/K F at the interior nodes
        q = np.zeros(n + 1)
        q[1:-1] = (1.0 - phin[1:-1]) / c["K"][1:-1] * self.wall_normal_force(c)
        rm = -(q[1:] - q[:-1])
        if dt is not None:
            rm -= dz * (c["phi_f"] - self.phi_faces(np.clip(so, S_MIN, S_MAX))) / dt
        rm[-1] = (p.volume - dz * np.sum(c["phi_f"])) / dt if dt is not None else p.volume - dz * np.sum(c["phi_f"])
        R[:, 0], R[:, 1], R[:, 2] = ru, rv, rl
        R[:-1, 3], R[:-1, 4] = rc, rm
        X = x.reshape(-1, NB)
        R[-1, 3], R[-1, 4] = -X[-1, 3], -X[-1, 4]
        return R.ravel()

    # --- scaled norms --------------------------------------------------------------------------------
    def norms(self, x, r=None):
        """Relative residuals: fluid and solid momentum (of the bed stress), mixing length (of kappa dz),
        rheology (relative error of I), wall-normal flux (of the local settling flux w_s phi), volume (of V)."""
        if r is None:
            r = self.residual(x)
        R = r.reshape(-1, NB)
        sc = self.p.stress_scale
        phi_f = self.phi_faces(np.clip(x.reshape(-1, NB)[:-1, 4], S_MIN, S_MAX))
        return dict(fluid=float(np.max(np.abs(R[:, 0])) / sc), solid=float(np.max(np.abs(R[:, 1])) / sc),
                    mixing=float(np.max(np.abs(R[:, 2])) / (self.kappa * self.dz)),
                    law=float(np.max(np.abs(R[:-1, 3]))),
                    flux=float(np.max(np.abs(R[:-2, 4]) / (self.ws * (phi_f[:-1] + 1e-12)))),
                    volume=float(abs(R[-2, 4]) / self.p.volume))

    def norm(self, x, r=None):
        return max(self.norms(x, r).values())

    # --- Jacobian by coloured finite differences ---------------------------------------------------------
    def _pattern(self):
        nb = self.n + 1
        N = nb * NB
        rows, cols = [], []
        self.colors = []
        mass_row = (nb - 2) * NB + 4
        for color in range(5 * NB):
            b0, comp = divmod(color, NB)
            blocks = np.arange(b0, nb, 5)
            cl = blocks * NB + comp
            self.colors.append(cl)
            for b, col in zip(blocks, cl):
                rb = np.arange(max(b - 2, 0), min(b + 2, nb - 1) + 1)
                rr = (rb[:, None] * NB + np.arange(NB)[None, :]).ravel()
                rr = rr[rr != mass_row]
                rows.append(rr)
                cols.append(np.full(rr.size, col))
        self.rows = np.concatenate(rows)
        self.cols = np.concatenate(cols)
        self.col_color = np.empty(N, dtype=int)
        for k, cl in enumerate(self.colors):
            self.col_color[cl] = k
        self.mass_row = mass_row
        self.N = N

    def jacobian(self, x, x_old=None, dt=None, r0=None):
        if r0 is None:
            r0 = self.residual(x, x_old, dt)
        h = 1e-7 * np.maximum(np.abs(x), 1.0)
        X = x.reshape(-1, NB)
        scale = np.tile([max(np.max(np.abs(X[:, 0])), 1e-3), max(np.max(np.abs(X[:, 1])), 1e-3),
                         max(np.max(np.abs(X[:, 2])), 1e-4) * 1e-1, 1.0, 1.0], X.shape[0])
        h = 1e-7 * np.maximum(np.abs(x), scale)
        diffs = np.empty((len(self.colors), x.size))
        for k, cl in enumerate(self.colors):
            xp = x.copy()
            xp[cl] += h[cl]
            diffs[k] = self.residual(xp, x_old, dt) - r0
        vals = diffs[self.col_color[self.cols], self.rows] / h[self.cols]
        # the solid-volume row, analytically: d/ds_f of -dz phi_f (divided by dt in pseudo-time)
        s = x.reshape(-1, NB)[:-1, 4]
        r = self.p.rheology
        ie = r.dilatancy * np.exp(np.clip(s, S_MIN, S_MAX))
        dphi = -r.phi_max * ie / (1.0 + ie) ** 2
        mrow = -self.dz * dphi / (dt if dt is not None else 1.0)
        mcols = np.arange(self.n) * NB + 4
        rows = np.concatenate((self.rows, np.full(self.n, self.mass_row)))
        cols = np.concatenate((self.cols, mcols))
        vals = np.concatenate((vals, mrow))
        return sp.csc_matrix((vals, (rows, cols)), shape=(self.N, self.N))

    # --- one Newton update -----------------------------------------------------------------------------
    def newton_step(self, x, x_old=None, dt=None):
        r = self.residual(x, x_old, dt)
        J = self.jacobian(x, x_old, dt, r)
        try:
            delta = -splu(J).solve(r)
        except (RuntimeError, ValueError):
            return None
        if not np.all(np.isfinite(delta)):
            return None
        D = delta.reshape(-1, NB)
        # trust region on the log-variables: ln tau and ln I change by at most 5 per update (whole step scaled)
        big = float(np.max(np.abs(D[:, 3:])))
        return x + (min(1.0, 5.0 / big) if big > 0 else 1.0) * delta


def state_from(prob, cp: CoupledProblem, sol, tail_length=1.0) -> np.ndarray:
    """Initial unknowns on this grid from a previous solution (any grid, drift or not).

    From a drift solution: its own ln tau_p, ln I interpolated. From a bedload-only solution: ln I from
    the stress ratio (inverse law) in the dense bed, from phi (I = I(phi)) where phi < 0.9 phi_max, with an
    exponential tail (decay length d) above its granular free surface, and tau_p there from the law
    tau_p = mu(I) rho_p (gamma d / I)^2 with the old shear rate."""
    z, zf = prob.z, 0.5 * (prob.z[1:] + prob.z[:-1])
    n = prob.z.size - 1
    X = np.zeros((n + 1, NB))
    X[:, 0] = np.interp(z, sol.z, sol.vx_f)
    X[:, 1] = np.interp(z, sol.z, sol.vx_p)
    r = prob.rheology
    st = sol.state
    if st.get("coupled") is not None:
        zf_old = sol.z_faces
        X[:-1, 3] = np.interp(zf, zf_old, np.log(st["coupled"]["tau"]))
        X[:-1, 4] = np.interp(zf, zf_old, st["coupled"]["s"])
    else:
        zf_old = sol.z_faces
        tau = np.interp(zf, zf_old, np.asarray(sol.faces["tau_p"], dtype=float))
        pres = np.interp(zf, zf_old, np.asarray(sol.faces["p_p"], dtype=float))
        phi_f = np.interp(zf, sol.z, sol.phi)
        gamma = np.maximum(np.abs(np.diff(X[:, 1])) / cp.dz, 1e-6)
        loaded = pres > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            mu = np.where(loaded, tau / np.where(loaded, pres, 1.0), r.mu_2)
        i_mu = inertial_from_regularised_friction(r, np.clip(mu, 0.0, r.mu_2 * (1 - 1e-9)), prob.reg)
        top = float(sol.bed_surface)
        phi_top = float(np.interp(top - prob.d, sol.z, sol.phi))
        tail = np.maximum(phi_top * np.exp(-np.clip(zf - top, 0.0, None) / (tail_length * prob.d)), 1e-24)
        phi_f = np.where(zf > top - prob.d, np.maximum(phi_f, tail), phi_f)
        phi_f = np.clip(phi_f, 1e-20, r.phi_max * (1.0 - 1e-12))
        i_phi = r.inertial_from_phi(phi_f)
        dense = phi_f >= 0.9 * r.phi_max
        inertial = np.where(dense, i_mu, i_phi)
        inertial = np.clip(inertial, math.exp(S_MIN), math.exp(S_MAX))
        tau_law = regularised_friction(r, inertial, prob.reg) * prob.rho_p * (gamma * prob.d / inertial) ** 2
        tau = np.where(dense & (tau > 0), tau, tau_law)
        X[:-1, 3] = np.log(np.maximum(tau, 1e-80))
        X[:-1, 4] = np.log(inertial)
    X[:-1, 4] = np.clip(X[:-1, 4], S_MIN, S_MAX)
    if st.get("coupled") is None:
        # tail consistency (a few Picard sweeps): tau_p from the solid x-balance integrated from the free
        # surface, v_p from the law integrated upward from the dense bed
        dense_top = int(np.nonzero(dense)[0].max()) if np.any(dense) else 0
        for _ in range(3):
            c = cp.closures(X.ravel())
            force = (prob.streamwise * c["phi"] + c["beta"] * (c["u"] - c["v"])) * cp.w
            tau_x = np.cumsum(force[::-1])[::-1][1:]
            tau_new = np.where(np.arange(n) > dense_top, np.maximum(tau_x, 1e-80), c["tau"])
            X[:-1, 3] = np.log(tau_new)
            c = cp.closures(X.ravel())
            gam = c["I"] * np.sqrt(c["P"] / prob.rho_p) / prob.d
            vv = X[:, 1].copy()
            for j in range(dense_top + 1, n):
                vv[j + 1] = vv[j] + cp.dz * gam[j]
            X[:, 1] = vv
    # mixing length consistent with phi
    phin = cp.nodes(cp.phi_faces(X[:-1, 4]))
    damp = (cp.phi_mix - np.minimum(phin, cp.phi_mix)) / cp.phi_mix
    X[:, 2] = cp.kappa * np.concatenate(([0.0], np.cumsum(0.5 * (damp[1:] + damp[:-1]) * cp.dz)))
    return X.ravel()


def march(cp: CoupledProblem, x0, *, tol=1e-10, newton_iterations=60, newton_first=True, max_steps=3000, dt0=None, verbose=False):
    """Steady state of the coupled system: Newton from x0 (fast path), else pseudo-transient continuation.
    Returns (x, iterations, dt_final, path) with path 'newton' or 'pseudo-transient'."""
    # fast path: Newton with backtracking on the steady residual
    x = x0.copy()
    best = cp.norm(x)
    for it in range(1, newton_iterations + 1 if newton_first else 0):
        new = cp.newton_step(x)
        if new is None:
            break
        lam, ok = 1.0, False
        for _ in range(6):
            trial = x + lam * (new - x)
            res = cp.norm(trial)
            if np.isfinite(res) and res < (1.0 - 1e-4 * lam) * best:
                ok = True
                break
            lam *= 0.5
        if not ok:
            break
        x, best = trial, res
        if verbose:
            print(f"newton {it} residual {res:.3e} step {lam:g}")
        if res < tol:
            return x, it, math.inf, "newton"
    x0 = x
    # pseudo-transient continuation from x0
    p = cp.p
    x = x0.copy()
    res = cp.norm(x)
    dt = dt0 if dt0 else 1e-3 * math.sqrt(p.d / p.g)
    dt_max = 1e12
    fails = 0
    for step in range(1, max_steps + 1):
        new = cp.newton_step(x, x, dt)
        res_new = cp.norm(new) if new is not None else np.inf
        if new is None or not np.isfinite(res_new) or res_new > 100.0 * res:
            dt *= 0.25
            fails += 1
            if dt < 1e-12 or fails > 60:
                raise ConvergenceError(f"twophase: pseudo-time step failed at dt = {dt:.2e} s "
                                       f"(residual {res:.3e})")
            continue
        growth = min(max(res / max(res_new, 1e-300), 0.5), 4.0)
        x, res = new, res_new
        fails = 0
        dt = min(dt * max(growth, 1.1), dt_max)
        if verbose and step % 10 == 0:
            print(f"step {step} dt {dt:.2e} residual {res:.3e} {cp.norms(x)}")
        if res < tol:
            return x, step, dt, "pseudo-transient"
    raise ConvergenceError(f"twophase: no steady state after {max_steps} pseudo-time steps "
                           f"(relative residual {res:.3e} > {tol:.1e})")


def finish(prob, cp: CoupledProblem, x, iterations, dt, path):
    """Package a converged coupled state as a :class:`TwoPhaseSolution` with its convergence evidence."""
    from bedload.laws.dimensionless import inertial_dry
    from bedload.laws.transport import einstein_number, transport_rate
    from bedload.twophase.model import TwoPhaseSolution

    c = cp.closures(x)
    norms = cp.norms(x)
    z, zf, w = prob.z, 0.5 * (prob.z[1:] + prob.z[:-1]), cp.w
    u, v, phi, tau, pres = c["u"], c["v"], c["phi"], c["tau"], c["P"]
    rho_f = prob.rho_ref
    visc = rho_f * (1.0 - 0.5 * (phi[1:] + phi[:-1])) * prob.nu_f * c["grad"]
    reyn = rho_f * c["nut_f"] * c["grad"]
    # the lead's column (packing envelope) must give the same fluid rows: a check of monotone profiles
    beta = c["beta"]
    res_col, _ = prob.column.residual_and_jacobian(u, u, None, phi, beta, v, True)
    column_check = float(np.max(np.abs(res_col[1:])) / prob.stress_scale)
    # mixture balance on the faces: S + R + tau_p = g sin a sum_{nodes above} (rho_f (1-phi) + rho_p phi) w
    above = np.cumsum(((rho_f * (1.0 - phi) + prob.rho_p * phi) * w)[::-1])[::-1][1:]
    rhs = prob.g * prob.sin_a * above
    mix = float(np.max(np.abs(visc + reyn + tau - rhs)) / (prob.stress_scale * rho_f))
    volume = float(cp.dz * np.sum(c["phi_f"]))
    qs = transport_rate(z, phi, v)
    rho_fc = prob.case.fluid.density
    grad_v = np.diff(v) / prob.dz
    to_nodes = lambda f: np.interp(z, zf, f)  # noqa: E731
    i_dry = inertial_dry(grad_v, prob.d, prob.rho_p, pres)
    # bed surface: where phi falls below half the packing
    half = 0.5 * prob.rheology.phi_max
    below = np.nonzero(c["phi_f"] < half)[0]
    bed_surface = float(zf[below[0]]) if below.size else float(z[-1])
    residual = max(norms.values())
    return TwoPhaseSolution(
        z=z.copy(), phi=phi.copy(), vx_p=v.copy(), vx_f=u.copy(), p_p=to_nodes(pres), tau_p=to_nodes(tau),
        mu=to_nodes(c["mu"]), I_dry=to_nodes(i_dry), shear_rate=to_nodes(grad_v), reynolds_stress=to_nodes(reyn),
        viscous_stress=to_nodes(visc), drift_velocity=c["ud"].copy(), qs=qs,
        qs_star=float(einstein_number(qs, prob.d, prob.rho_p, rho_fc)),
        shields=float(np.max(reyn) / ((prob.rho_p - rho_fc) * prob.g * prob.d)),
        residual=residual, iterations=iterations, fluid_residual=norms["fluid"],
        solid_residual=max(norms["solid"], norms["law"], norms["flux"]), mixture_residual=mix,
        solid_volume=volume, bed_surface=bed_surface, water_depth_d=prob.case.channel.water_depth, z_faces=zf,
        faces=dict(tau_p=tau, p_p=pres, mu=c["mu"], I_dry=i_dry, reynolds_stress=reyn, viscous_stress=visc,
                   shear_rate=grad_v, phi=c["phi_f"]),
        solid=dict(z=zf.copy(), phi=c["phi_f"].copy()),
        state=dict(x=x.copy(), dt=dt, cells=prob.cells, path=path, norms=norms, column_check=column_check,
                   volume_error=abs(volume - prob.volume) / prob.volume,
                   coupled=dict(tau=tau.copy(), s=c["s"].copy())),
    )


def solve_coupled(prob, initial=None, *, tol=1e-10, verbose=False, **bedload_kwargs):
    """Steady EE solution with the drift velocity (see the module docstring). ``initial``: a previous
    solution (drift or not, any grid); by default the bedload-only solution of the same case (the fast
    no-drift solver), from which the pseudo-time march lifts the suspension."""
    from bedload.twophase.model import solve as solve_split

    cp = CoupledProblem(prob)
    if initial is None:
        initial = solve_split(prob.case, cells=prob.cells, suspension=False, **bedload_kwargs)
    x0 = state_from(prob, cp, initial)
    x, iterations, dt, path = march(cp, x0, tol=tol, verbose=verbose)
    return finish(prob, cp, x, iterations, dt, path)
