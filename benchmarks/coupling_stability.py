"""Why the damped bed failed: the stability of the fluid update over a deposited bed, for two ways of handing
the grains' reaction to the fluid and two mixing-length closures.

The fluid sees the grains through the drag they felt in the last period, D_j = sum_p W_jp k_p (u(z_p) - v_p)
per unit volume, with u(z_p) = sum_i N_i(z_p) u_i sampled at the grain centre (hat functions N). The
implicit update is beta_j (u_new - u_old) + D_j(u_old) with beta_j = sum_p W_jp k_p. Over a still bed
(v_p = 0, k_p frozen) the period-to-period map u_old -> u_new is a fixed point iteration whose Jacobian J
must have a spectral radius below one. Two spreadings W of the reaction:

* ``volume``: over the grain's volume (the exact sliced volumes), as bedload 0.1 did;
* ``hat``: through the same hat functions that sample u (W = N^T), as now.

Two closures: ``literal`` (l_m from the raw phi, turbulence leaks into the bed) and ``envelope`` (the packed
bed fully damped). The script prints rho(J) and the wavelength of the least stable mode, then iterates the
map from a perturbed steady state for ``--periods`` fluid periods and prints the growth of the perturbation.

    python benchmarks/coupling_stability.py examples/cases/el_h13.toml
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from bedload.case import load_case
from bedload.coarse import SliceGrid, force_density, sliced_volumes
from bedload.coupling.averaging import ProfileTransfer, hat_density, particle_profiles
from bedload.coupling.simulation import PHI_CAP, dem_params
from bedload.dem import build_bed
from bedload.fluid import FluidColumn
from bedload.fluid import column as column_module
from bedload.laws.drag import drag_speed_product


def literal_mixing_length(z, phi, phi_max=0.61, kappa=0.41):
    """The closure of bedload 0.1: the integral of the raw phi clipped at phi_max."""
    damping = (phi_max - np.minimum(phi, phi_max)) / phi_max
    return kappa * np.concatenate(([0.0], np.cumsum(0.5 * (damping[1:] + damping[:-1]) * np.diff(z))))


def reaction_operators(case, positions, radii, z_nodes, k):
    """Matrices R with D = R @ u (N/m^3 per m/s) for the two spreadings, the grains at rest."""
    lx, ly = case.cell_size
    grid = SliceGrid.from_bounds(0.0, z_nodes[-1], case.numerics.slice_thickness * case.d, lx, ly)
    transfer = ProfileTransfer(grid, z_nodes)
    weights = sliced_volumes(grid, positions[:, 2], radii)
    n = z_nodes.size
    volume, hat = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        sampled = k * np.interp(positions[:, 2], z_nodes, e)
        volume[:, i] = transfer.density(force_density(weights, sampled))
        hat[:, i] = hat_density(z_nodes, positions[:, 2], sampled, grid.area)
    _, prof = particle_profiles(grid, positions[:, 2], radii, np.zeros_like(positions))
    phi = np.minimum(transfer.average(prof["phi"]), PHI_CAP)
    return {"volume": volume, "hat": hat}, phi


def update_map(fluid: FluidColumn, reaction: np.ndarray, phi: np.ndarray, dt: float):
    """u_old -> u_new of one coupling period over the still bed."""
    beta = reaction.sum(axis=1)

    def step(u_old):
        fluid.u = u_old.copy()
        drag = reaction @ u_old
        v_eff = np.where(beta > 0, u_old - drag / np.where(beta > 0, beta, 1.0), 0.0)
        fluid.step(dt, phi=phi, beta=beta, vp=v_eff)
        return fluid.u.copy()

    return step


def spectral_radius(step, u_star, eps=1e-7):
    n = u_star.size
    base = step(u_star)
    jac = np.empty((n, n))
    for i in range(n):
        du = np.zeros(n)
        du[i] = eps
        jac[:, i] = (step(u_star + du) - base) / eps
    values, vectors = np.linalg.eig(jac)
    worst = int(np.argmax(np.abs(values)))
    return float(np.abs(values[worst])), np.real(vectors[:, worst])


def dominant_wavelength(z, mode, z_lo, z_hi):
    inside = (z >= z_lo) & (z <= z_hi)
    signal = mode[inside] - mode[inside].mean()
    spectrum = np.abs(np.fft.rfft(signal))
    freqs = np.fft.rfftfreq(signal.size, d=z[1] - z[0])
    k = int(np.argmax(spectrum[1:])) + 1
    return 1.0 / freqs[k]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("case", type=Path)
    parser.add_argument("--periods", type=int, default=300, help="fluid periods to iterate the perturbed map")
    args = parser.parse_args(argv)
    case = load_case(args.case)
    d = case.d
    info = build_bed(dem_params(case), case.derived().mobile_particles, seed=case.numerics.seed,
                     friction=case.numerics.deposition_friction)
    state = info.system.state()
    pos, radii = state["positions"], state["radii"]
    fluid = FluidColumn.from_case(case)
    z = fluid.z
    f = case.fluid
    print(f"{case.name}: {pos.shape[0]} grains, bed packing {info.packing_fraction:.3f}, top {info.bed_top / d:.2f} d, "
          f"{z.size} fluid nodes")
    print("| reaction spread | closure | rho(J) | least stable mode: wavelength (d) | perturbation after "
          f"{args.periods} periods |")
    print("|---|---|---|---|---|")
    for closure_name, closure in (("literal", literal_mixing_length), ("envelope", column_module.mixing_length)):
        original = column_module.mixing_length
        column_module.mixing_length = closure
        try:
            # the steady state over the still bed (hat spreading: a stable iteration to reach it)
            lx, ly = case.cell_size
            area = lx * ly
            grid = SliceGrid.from_bounds(0.0, z[-1], case.numerics.slice_thickness * d, lx, ly)
            _, prof = particle_profiles(grid, pos[:, 2], radii, np.zeros_like(pos))
            phi = np.minimum(ProfileTransfer(grid, z).average(prof["phi"]), PHI_CAP)
            fluid.u = np.zeros_like(z)
            for _ in range(30):
                u_p = np.interp(pos[:, 2], z, fluid.u)
                phi_p = np.interp(pos[:, 2], z, phi)
                k = 0.5 * f.density * math.pi * d**2 / 4 * drag_speed_product(np.abs(u_p), d, f.viscosity, phi_p,
                                                                             case.drag_law)
                before = fluid.u.copy()
                fluid.steady(phi=phi, beta=hat_density(z, pos[:, 2], k, area), vp=0.0)
                if np.max(np.abs(fluid.u - before)) < 1e-9 * np.max(np.abs(fluid.u)):
                    break
            u = fluid.u.copy()
            ops, _ = reaction_operators(case, pos, radii, z, k)
            for spread in ("volume", "hat"):
                step = update_map(fluid, ops[spread], phi, case.numerics.fluid_period)
                u_star = u.copy()
                for _ in range(200):                 # the map's own fixed point (if it converges)
                    u_star = step(u_star)
                    if not np.all(np.isfinite(u_star)) or np.max(np.abs(u_star)) > 1e3:
                        u_star = u.copy()
                        break
                rho, mode = spectral_radius(step, u_star)
                wave = dominant_wavelength(z, mode, 0.0, info.bed_top) / d
                rng = np.random.default_rng(0)
                perturbed = u_star + 1e-4 * rng.standard_normal(z.size) * (z < info.bed_top)
                perturbed[0] = 0.0
                start = np.max(np.abs(perturbed - u_star))
                for _ in range(args.periods):
                    perturbed = step(perturbed)
                    if not np.all(np.isfinite(perturbed)) or np.max(np.abs(perturbed)) > 1e3:
                        break
                growth = np.max(np.abs(perturbed - u_star)) / start
                print(f"| {spread} | {closure_name} | {rho:.4f} | {wave:.2f} | x {growth:.3g} |", flush=True)
        finally:
            column_module.mixing_length = original
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
