"""Measured normal restitution and contact duration of a head-on collision against the step fraction.

The collision starts at a random phase inside a step, so each (e_n, fraction) pair is run for 16 phases;
the table gives the mean and the extreme relative errors. Usage: python benchmarks/restitution_vs_step.py
"""

import numpy as np

from bedload.dem import DemParams, ParticleSystem, contact_duration

D = 1e-3


def collision(e: float, fraction: float, phase: float) -> tuple[float, float]:
    p = DemParams(diameter=D, density=2500.0, restitution=e, friction=0.4, stiffness_n=1e3, time_step=None,
                  gravity=(0.0, 0.0, 0.0), cell_x=10 * D, cell_y=10 * D, step_fraction=fraction)
    v0 = 0.1
    x = np.array([[5 * D, 5 * D, 5 * D], [6 * D + (1 + phase) * v0 * p.time_step, 5 * D, 5 * D]])
    system = ParticleSystem(p, x, 0.5 * D, [False, False], velocities=[[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]])
    t_c = contact_duration(0.5 * p.mass, p.stiffness_n, e)
    touching = 0
    for _ in range(int(2 * t_c / p.time_step) + 3):
        system.run(1)
        touching += len(system.contacts().i) > 0 and np.any(system.contacts().force != 0)
    u = system.velocities.numpy()[:, 0]
    return (u[1] - u[0]) / v0 / e - 1, touching * p.time_step / t_c - 1


def main() -> None:
    print("| e_n | dt / t_c0 | restitution error: mean | min | max | duration error: mean |")
    print("|---|---|---|---|---|---|")
    for e in (0.5, 0.9):
        for fraction in (1 / 10, 1 / 20, 1 / 50, 1 / 200):
            errors = np.array([collision(e, fraction, phase) for phase in np.linspace(0, 1, 16, endpoint=False)])
            r, t = errors[:, 0], errors[:, 1]
            print(f"| {e} | 1/{round(1 / fraction)} | {r.mean():+.2%} | {r.min():+.2%} | {r.max():+.2%} | {t.mean():+.2%} |")


if __name__ == "__main__":
    main()
