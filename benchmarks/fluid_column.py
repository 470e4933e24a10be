"""Benchmark (not a test): a 1000-cell turbulent column over a static bed, from rest to its steady state.

Run: .venv/bin/python benchmarks/fluid_column.py
"""

import time

import numpy as np

from bedload.fluid import FluidColumn


def main(cells: int = 1000, repeats: int = 20) -> None:
    h, d = 0.168, 0.006
    z = np.linspace(0.0, h, cells + 1)
    phi = 0.6 * 0.5 * (1 - np.tanh((z - 0.063) / (0.5 * d)))
    beta = 0.75 * phi * 1000.0 / d * 0.4 * 0.3 * (1 - phi) ** -3.1
    times = []
    for _ in range(repeats):
        column = FluidColumn(z, slope=0.05)
        start = time.perf_counter()
        state = column.steady(phi=phi, beta=beta, vp=0.0, tol=1e-10)
        times.append(time.perf_counter() - start)
    print(f"{cells}-cell column to steady state (residual {state.residual:.1e}, {state.iterations} Newton "
          f"iterations): median {np.median(times) * 1e3:.2f} ms, min {np.min(times) * 1e3:.2f} ms")
    column = FluidColumn(z, slope=0.05)
    start = time.perf_counter()
    for _ in range(1000):
        column.step(0.01, phi=phi, beta=beta)
    print(f"1000 coupling steps (dt_f = 0.01 s, one linearisation each): {(time.perf_counter() - start):.3f} s")


if __name__ == "__main__":
    main()
