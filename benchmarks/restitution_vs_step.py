"""Measured normal restitution and contact duration of a head-on collision against the time step.

Two equal grains (or one grain against a fixed one, ``--fixed``) collide head-on; the collision starts at
a random phase inside a step, so each (e_n, k_n, dt) case is run for ``--phases`` phases (default 16) and
the table gives the mean, standard deviation and extreme relative errors of the measured restitution
(relative normal speed after / before, over e_n, minus 1) and the mean error of the contact duration
counted in whole steps (against the analytic t_c of the non-tensile dashpot).

The time step is ``fraction * pi sqrt(m_eff/k_n)`` with m_eff = m/2 (``DemParams.step_fraction``), so it
scales with the contact duration: halving k_n lengthens both by sqrt(2) and, since the linear
spring-dashpot has no other time scale, leaves the restitution statistics unchanged (the
``--stiffness-factor`` cases show it). Against a fixed grain m_eff = m and the contact lasts sqrt(2)
longer, so the same step is a fraction sqrt(2) smaller of it.

Usage: python benchmarks/restitution_vs_step.py [--restitution 0.5 0.7] [--fraction 1/10 1/6.4]
[--stiffness-factor 1 0.5] [--fixed] [--phases 16]
"""

import argparse
from fractions import Fraction

import numpy as np

from bedload.dem import DemParams, ParticleSystem, contact_duration

D = 1e-3
K_N = 1e3  # N/m, scaled by --stiffness-factor


def collision(e: float, fraction: float, phase: float, stiffness: float, fixed: bool) -> tuple[float, float]:
    """(restitution error, duration error) of one head-on collision starting ``phase`` steps before contact."""
    p = DemParams(diameter=D, density=2500.0, restitution=e, friction=0.4, stiffness_n=stiffness, time_step=None,
                  gravity=(0.0, 0.0, 0.0), cell_x=10 * D, cell_y=10 * D, step_fraction=fraction)
    v0 = 0.1
    if fixed:
        x = np.array([[5 * D, 5 * D, 5 * D], [6 * D + (1 + phase) * v0 * p.time_step, 5 * D, 5 * D]])
        system = ParticleSystem(p, x, 0.5 * D, [True, False], velocities=[[0, 0, 0], [-v0, 0, 0]])
        m_eff = p.mass
    else:
        x = np.array([[5 * D, 5 * D, 5 * D], [6 * D + (1 + phase) * v0 * p.time_step, 5 * D, 5 * D]])
        system = ParticleSystem(p, x, 0.5 * D, [False, False], velocities=[[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]])
        m_eff = 0.5 * p.mass
    t_c = contact_duration(m_eff, p.stiffness_n, e)
    touching = 0
    for _ in range(int(2 * t_c / p.time_step) + 3):
        system.run(1)
        contacts = system.contacts()
        touching += len(contacts.i) > 0 and np.any(contacts.force != 0)
    u = system.velocities.numpy()[:, 0]
    return (u[1] - u[0]) / v0 / e - 1, touching * p.time_step / t_c - 1


def parse_fraction(text: str) -> float:
    """'1/6.4' or '0.156' -> float."""
    if "/" in text:
        num, den = text.split("/")
        return float(num) / float(den)
    return float(Fraction(text))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--restitution", nargs="+", type=float, default=[0.5, 0.9])
    parser.add_argument("--fraction", nargs="+", default=["1/10", "1/20", "1/50", "1/200"],
                        help="dt / (pi sqrt(m/(2 k_n))), e.g. 1/10 1/6.4")
    parser.add_argument("--stiffness-factor", nargs="+", type=float, default=[1.0],
                        help="k_n as a multiple of the reference (1 and 0.5 compare k_n with k_n/2)")
    parser.add_argument("--fixed", action="store_true", help="a grain against a fixed grain (m_eff = m)")
    parser.add_argument("--phases", type=int, default=16)
    args = parser.parse_args()
    pair = "grain on fixed grain" if args.fixed else "two equal grains"
    print(f"head-on collision, {pair}, {args.phases} phases per row")
    print("| e_n | k_n | dt / t_c0 | restitution error: mean | std | min | max | duration error: mean |")
    print("|---|---|---|---|---|---|---|---|")
    for e in args.restitution:
        for text in args.fraction:
            fraction = parse_fraction(text)
            for factor in args.stiffness_factor:
                phases = np.linspace(0, 1, args.phases, endpoint=False)
                errors = np.array([collision(e, fraction, ph, factor * K_N, args.fixed) for ph in phases])
                r, t = errors[:, 0], errors[:, 1]
                k_label = "k_n" if factor == 1.0 else f"{factor:g} k_n"
                print(f"| {e} | {k_label} | {text} | {r.mean():+.2%} | {r.std():.2%} | {r.min():+.2%} | "
                      f"{r.max():+.2%} | {t.mean():+.2%} |", flush=True)


if __name__ == "__main__":
    main()
