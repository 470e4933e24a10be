"""Benchmark (not a test): the 40-point EE sweep theta = 0.02 ... 0.8 of examples/cases/r2d6s2.toml.

    .venv/bin/python benchmarks/twophase_sweep.py [--out DIR]

Target: < 10 s on a laptop core. Prints the time, the solves per point and a few Qs* values.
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
    args = parser.parse_args()
    case = the_case()
    targets = np.geomspace(0.02, 0.8, args.points)
    t0 = time.perf_counter()
    ds = sweep(case, targets)
    elapsed = time.perf_counter() - t0
    err = np.max(np.abs(ds["shields"].values / targets - 1))
    print(f"{args.points}-point sweep: {elapsed:.2f} s ({elapsed / args.points:.3f} s per point); "
          f"worst Shields error {100 * err:.2f} %")
    for th in (0.1, 0.2, 0.4, 0.7):
        q = np.interp(np.log(th), np.log(ds["shields"].values), np.log(np.maximum(ds["qs_star"].values, 1e-30)))
        print(f"theta {th:.2f}: Qs* {np.exp(q):.4g}  MPM {float(meyer_peter_muller(th)):.4g}  "
              f"Wong-Parker {float(wong_parker(th)):.4g}")
    if args.out:
        write_sweep(ds, args.out)
        print("wrote", args.out)


if __name__ == "__main__":
    main()
