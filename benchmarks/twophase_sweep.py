"""Benchmark (not a test): the 40-point EE sweep theta = 0.02 ... 0.8 of examples/cases/r2d6s2.toml.

    .venv/bin/python benchmarks/twophase_sweep.py [--out DIR] [--points N] [--variant drift|bedload|both]

Both variants by default: the paper's model (drift velocity) and the bedload-only one. Target (issue 12):
< 20 s for 40 points with the drift. Prints the CPU and wall time of each sweep, its worst Shields miss,
Qs* at theta = 0.05 / 0.1 / 0.2 / 0.4 / 0.7 and the threshold theta where Qs* = 1e-2.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from bedload.case import case_from_dict, load_case
from bedload.laws.transport import meyer_peter_muller, wong_parker
from bedload.twophase import sweep, write_sweep

CASE = Path(__file__).resolve().parents[1] / "examples" / "cases" / "r2d6s2.toml"


def the_case():
    if CASE.is_file():
        return load_case(CASE)
    return case_from_dict(dict(
        name="r2d6s2", particles=dict(diameter=0.006, density=2500.0, restitution=0.5, friction=0.4),
        channel=dict(slope=0.05, cell_length=30, cell_width=30, mobile_layers=10, water_depth=17.5)))


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--points", type=int, default=40)
    parser.add_argument("--variant", choices=("drift", "bedload", "both"), default="both")
    args = parser.parse_args()
    case = the_case()
    targets = np.geomspace(0.02, 0.8, args.points)
    variants = {"drift": [True], "bedload": [False], "both": [True, False]}[args.variant]
    for suspension in variants:
        name = "drift velocity (paper)" if suspension else "bedload only"
        t0, c0 = time.perf_counter(), time.process_time()
        ds = sweep(case, targets, suspension=suspension)
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        err = np.max(np.abs(ds["shields"].values / targets - 1))
        print(f"{name}: {args.points}-point sweep {elapsed:.2f} s wall, {cpu:.2f} s CPU "
              f"({cpu / args.points:.3f} CPU s per point); worst Shields miss {100 * err:.2f} %")
        log_theta = np.log(ds["shields"].values)
        log_q = np.log(np.maximum(ds["qs_star"].values, 1e-30))
        for th in (0.05, 0.1, 0.2, 0.4, 0.7):
            q = np.exp(np.interp(np.log(th), log_theta, log_q))
            print(f"  theta {th:.2f}: Qs* {q:.4g}  MPM {float(meyer_peter_muller(th)):.4g}  "
                  f"Wong-Parker {float(wong_parker(th)):.4g}")
        onset = np.exp(np.interp(np.log(1e-2), log_q, log_theta))
        print(f"  threshold (Qs* = 1e-2): theta = {onset:.4f}")
        if args.out:
            out = Path(args.out) / ("drift" if suspension else "bedload")
            write_sweep(ds, out)
            print("  wrote", out)


if __name__ == "__main__":
    main()
