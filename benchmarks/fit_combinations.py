"""The mu(I)/phi(I) fit for each combination of cell, averaging and diameters (issue 23, item 1).

    python benchmarks/fit_combinations.py RUNS_DIR [RUNS_DIR ...] [--n-bootstrap 1000] [--seed 0]
                                          [--md OUT.md] [--json OUT.json] [--figure OUT_PREFIX]

Each ``RUNS_DIR`` is a campaign directory (its ``runs/<name>/profiles.nc``) or a directory of run directories;
every finished run (one holding ``profiles.nc``) is read. The runs are grouped by their cell (``cell_length``
in d) and averaging duration (s), both read from the case each run stored; within a group the fit is made
on each diameter alone and, where the group holds several, on the diameters pooled (the paper pooled
d = 3, 6 and 12 mm, section 5.1, figure figFitmuI). All runs of the same diameters across groups are not
mixed: a combination is one cell and one averaging.

Every fit is ``bedload fit`` with the paper's choices: I_dry in [1e-2, 3], phi_max fixed at 0.61, every
slice one point of equal weight, 95 % stratified block-bootstrap intervals
(:func:`bedload.rheology.fitting.fit_points`). A parameter whose interval holds the paper's value is
marked ``*`` in the table. ``--figure`` draws figFitmuI (:func:`bedload.rheology.figures.plot_fit`) of the
group with the most diameters (ties: the largest cell, then the longest averaging).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import xarray as xr

from bedload.rheology.analysis import run_case
from bedload.rheology.fitting import collect_points, fit_points, write_fit

PARAMS = ("mu_s", "mu_2", "I0", "b")
PAPER = {"mu_s": 0.35, "mu_2": 0.97, "I0": 0.69, "b": 0.31}
FIT = {"range_": (1e-2, 3.0), "inertial": "dry", "phi_max": 0.61}


def finished_runs(directory: Path) -> list[Path]:
    """The run directories holding profiles.nc under a campaign directory or a directory of runs."""
    directory = Path(directory)
    base = directory / "runs" if (directory / "runs").is_dir() else directory
    return sorted(p.parent for p in base.glob("*/profiles.nc"))


def describe(run: Path) -> dict:
    """Cell (d), averaging (s), diameter (mm), Shields number reached, of a finished run."""
    with xr.open_dataset(run / "profiles.nc", engine="h5netcdf") as ds:
        case = run_case(ds)
        shields = float(ds["shields"])
        averaging = float(ds.attrs.get("averaging_duration", case.numerics.averaging_duration))
    return {"run": str(run), "name": run.name, "cell_d": float(case.channel.cell_length),
            "averaging_s": round(averaging), "diameter_mm": round(case.d * 1e3, 6), "shields": shields}


def combinations(runs: list[dict]) -> list[dict]:
    """Each (cell, averaging) group: every diameter alone, and the diameters pooled where there are several."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        groups.setdefault((r["cell_d"], r["averaging_s"]), []).append(r)
    out = []
    for (cell, averaging), members in sorted(groups.items()):
        diameters = sorted({r["diameter_mm"] for r in members})
        subsets = [[d] for d in diameters] + ([diameters] if len(diameters) > 1 else [])
        for subset in subsets:
            chosen = [r for r in members if r["diameter_mm"] in subset]
            out.append({"cell_d": cell, "averaging_s": averaging, "diameters_mm": subset,
                        "runs": [r["run"] for r in chosen], "names": [r["name"] for r in chosen],
                        "shields": sorted(r["shields"] for r in chosen)})
    return out


def _cell(result: dict, name: str) -> str:
    lo, hi = result[name + "_ci"]
    mark = " *" if lo <= PAPER[name] <= hi else ""
    return f"{result[name]:.3f} [{lo:.3f}, {hi:.3f}]{mark}"


def markdown(rows: list[dict]) -> str:
    lines = ["| cell (d) | averaging (s) | d (mm) | runs | theta reached | mu_s | mu_2 | I0 | b |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        fit = row["fit"]
        theta = f"{min(row['shields']):.3f}-{max(row['shields']):.3f}"
        lines.append(f"| {row['cell_d']:g} | {row['averaging_s']:g} | {', '.join(f'{d:g}' for d in row['diameters_mm'])} "
                     f"| {len(row['runs'])} | {theta} | " + " | ".join(_cell(fit, p) for p in PARAMS) + " |")
    lines.append("| paper (30, 300) | | 3, 6, 12 | | | " + " | ".join(f"{PAPER[p]:g}" for p in PARAMS) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", nargs="+", type=Path)
    parser.add_argument("--n-bootstrap", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--md", type=Path)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--figure", type=Path, help="prefix of the figFitmuI figure files")
    args = parser.parse_args(argv)

    runs = [describe(r) for d in args.dirs for r in finished_runs(d)]
    if not runs:
        print("error: no finished run (no runs/*/profiles.nc) under " + ", ".join(map(str, args.dirs)),
              file=sys.stderr)
        return 2
    rows = combinations(runs)
    points_of: dict[tuple, object] = {}
    for k, row in enumerate(rows, start=1):
        start = time.perf_counter()
        points = collect_points(row["runs"])
        row["fit"] = {key: value for key, value in fit_points(points, n_bootstrap=args.n_bootstrap, seed=args.seed,
                                                              **FIT).items() if key != "collapse"}
        points_of[(row["cell_d"], row["averaging_s"], tuple(row["diameters_mm"]))] = points
        print(f"[{k}/{len(rows)}] cell {row['cell_d']:g} d, {row['averaging_s']:g} s, d = {row['diameters_mm']} mm, "
              f"{len(row['runs'])} runs: mu_s {row['fit']['mu_s']:.3f}, I0 {row['fit']['I0']:.3f} "
              f"({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    text = markdown(rows)
    print(text)
    if args.md:
        args.md.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.md.with_suffix(args.md.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(args.md)
    if args.json:
        write_fit({"fit_options": {"range": list(FIT["range_"]), "inertial": FIT["inertial"],
                                   "phi_max": FIT["phi_max"], "n_bootstrap": args.n_bootstrap, "seed": args.seed},
                   "paper": PAPER, "combinations": rows}, args.json)
    if args.figure:
        from bedload.rheology.figures import plot_fit

        best = max(rows, key=lambda r: (len(r["diameters_mm"]), r["cell_d"], r["averaging_s"]))
        key = (best["cell_d"], best["averaging_s"], tuple(best["diameters_mm"]))
        plot_fit(points_of[key], dict(best["fit"], range=list(FIT["range_"]), inertial=FIT["inertial"]), args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
