"""The mu(I)/phi(I) fit for each combination of cell, averaging and diameters (issue 23, item 1).

    python benchmarks/fit_combinations.py RUNS_DIR [RUNS_DIR ...] [--n-bootstrap 1000] [--seed 0]
                                          [--md OUT.md] [--json OUT.json] [--figure OUT_PREFIX]
                                          [--bins OUT.md]

Each ``RUNS_DIR`` is a campaign directory (its ``runs/<name>/profiles.nc``) or a directory of run directories;
every finished run (one holding ``profiles.nc``) is read. The runs are grouped by their cell (``cell_length``
in d) and averaging duration (s), both read from the case each run stored; within a group the fit is made
on each diameter alone and, where the group holds several, on the diameters pooled (the paper pooled
d = 3, 6 and 12 mm, section 5.1, figure figFitmuI). All runs of the same diameters across groups are not
mixed: a combination is one cell and one averaging.

Every fit is ``bedload fit`` with the paper's choices: I_dry in [1e-2, 3], phi_max fixed at 0.61, every
slice one point of equal weight, 95 % stratified block-bootstrap intervals
(:func:`bedload.rheology.fitting.fit_points`). A parameter whose interval holds the paper's value is
marked ``*`` in the table. ``--targets 0.1,0.3,0.6`` keeps only the runs of
those target Shields numbers, so that every diameter is fitted on the same design (the fit depends on which
Shields numbers, hence which ranges of I, the runs cover). ``--figure`` draws figFitmuI (:func:`bedload.rheology.figures.plot_fit`) of the
group with the most diameters (ties: the largest cell, then the longest averaging). ``--bins`` writes, for
each group, the mean mu of each diameter in quarter-decade bins of I_dry within the range, with its standard
error (:func:`bedload.rheology.binning.diameter_bins`), beside the paper's curve: where the diameters part.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import xarray as xr

from bedload.io.atomic import write_text
from bedload.laws.rheology import PAPER_BEDLOAD
from bedload.rheology.analysis import run_case
from bedload.rheology.binning import diameter_bins
from bedload.rheology.fitting import collect_points, fit_points, write_fit

PARAMS = ("mu_s", "mu_2", "I0", "b")
PAPER = {"mu_s": PAPER_BEDLOAD.mu_s, "mu_2": PAPER_BEDLOAD.mu_2, "I0": PAPER_BEDLOAD.i0, "b": PAPER_BEDLOAD.dilatancy}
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
            "averaging_s": round(averaging), "diameter_mm": round(case.d * 1e3, 6), "shields": shields,
            "target": case.channel.shields}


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


def bins_markdown(groups: dict) -> str:
    """Per (cell, averaging) group, the quarter-decade mean mu of each diameter (``groups``: key -> points of
    all its diameters pooled)."""
    lo, hi = FIT["range_"]
    out = []
    for (cell, averaging), points in sorted(groups.items()):
        per_diameter = {round(d * 1e3, 6): b for d, b in diameter_bins(points, points.I_dry, lo, hi, 4).items()}
        table = {}
        for d, b in per_diameter.items():
            for i, m, e in zip(b["I"], b["mu"], b["mu_stderr"]):
                table.setdefault(int(math.floor(math.log10(i) * 4 + 1e-9)), {})[d] = (m, e)  # the bin of its mean
        out.append(f"cell {cell:g} d, {averaging:g} s of averaging:\n")
        out.append("| I_dry | " + " | ".join(f"mu, d = {d:g} mm" for d in per_diameter) + " | paper's curve |")
        out.append("|---|" + "---|" * (len(per_diameter) + 1))
        for key in sorted(table):
            a, b_ = 10 ** (key / 4), 10 ** ((key + 1) / 4)
            cells = [f"{table[key][d][0]:.3f} +- {table[key][d][1]:.3f}" if d in table[key] else "" for d in per_diameter]
            mid = 10 ** ((key + 0.5) / 4)
            out.append(f"| {a:.2g}-{b_:.2g} | " + " | ".join(cells) + f" | {float(PAPER_BEDLOAD.mu(mid)):.3f} |")
        out.append("")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", nargs="+", type=Path)
    parser.add_argument("--n-bootstrap", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--md", type=Path)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--figure", type=Path, help="prefix of the figFitmuI figure files")
    parser.add_argument("--targets", help="only the runs of these target Shields numbers (comma-separated): the "
                        "same design for every diameter")
    parser.add_argument("--bins", type=Path, help="per-diameter quarter-decade means of mu, as markdown")
    args = parser.parse_args(argv)

    runs = [describe(r) for d in args.dirs for r in finished_runs(d)]
    if args.targets:
        wanted = [float(t) for t in args.targets.split(",")]
        runs = [r for r in runs if r["target"] is not None and any(abs(r["target"] - t) < 1e-9 for t in wanted)]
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
    if args.bins:
        widest = {}
        for row in rows:      # each group's row with the most diameters: its points hold them all
            key = (row["cell_d"], row["averaging_s"])
            if key not in widest or len(row["diameters_mm"]) > len(widest[key]["diameters_mm"]):
                widest[key] = row
        write_text(args.bins, bins_markdown({k: points_of[(k[0], k[1], tuple(r["diameters_mm"]))]
                                             for k, r in widest.items()}))
    text = markdown(rows)
    print(text)
    if args.md:
        write_text(args.md, text)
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
