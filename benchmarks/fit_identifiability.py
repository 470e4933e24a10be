"""Which of the four mu(I)/phi(I) parameters do the runs on I_dry in [1e-2, 3] determine? (issue 32, item 3)

    python benchmarks/fit_identifiability.py RUNS_DIR [--n-bootstrap 400] [--seed 0] [--json OUT.json]
                                             [--md OUT.md]

``RUNS_DIR`` is a campaign directory or a directory of run directories (each holding ``profiles.nc``), e.g.
``docs/validation/converged``. The fit is ``bedload fit``'s (:func:`bedload.rheology.fitting.fit_points`:
I_dry in [1e-2, 3], phi_max 0.61, every slice one point of equal weight). Three measurements:

1. **Bootstrap correlations** of (mu_s, mu_2, I0) over the stratified block-bootstrap refits: a correlation
   near +-1 says the data fix a combination of two parameters, not each.
2. **Profiles of the misfit**: I0 held at values from 0.4 to 1.2 (and mu_s at values from 0.30 to 0.36),
   the other mu parameters refitted. For each, the rms residual's increase over the best fit and the largest
   distance between the refitted curve and the best one on [1e-2, 3]. A parameter is determined when moving
   it moves the curve; it is not when the curve stays within the data's errors while the parameter moves by
   more than its interval.
3. **The curves of given parameter sets** against each other on [1e-2, 3]: the project's converged fit, the
   paper's law, and any ``--compare mu_s,mu_2,I0`` triples.

Prints a Markdown report (``--md`` writes it, atomically); ``--json`` writes the numbers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from report_outputs import check_report_outputs, write_report

from bedload.laws.rheology import PAPER_BEDLOAD, friction_coefficient
from bedload.rheology.fitting import collect_points, fit_points

RANGE = (1e-2, 3.0)
PHI_MAX = 0.61
GRID = np.logspace(np.log10(RANGE[0]), np.log10(RANGE[1]), 400)


def finished_runs(directory: Path) -> list[Path]:
    base = directory / "runs" if (directory / "runs").is_dir() else directory
    return sorted(p.parent for p in base.glob("*/profiles.nc"))


def curve(params, x=GRID) -> np.ndarray:
    """mu(I) of (mu_s, mu_2, I0) on the grid (paper eq. for the bedload fit, laws.rheology)."""
    mu_s, mu_2, i0 = params
    return friction_coefficient(x, mu_s, mu_2, i0)


def fit_with_fixed(x, y, fixed: str, value: float):
    """(mu_s, mu_2, I0) minimising the squared residuals with one of them held at ``value``."""
    from scipy.optimize import least_squares

    names = ("mu_s", "mu_2", "I0")
    free = [n for n in names if n != fixed]
    start = {"mu_s": 0.32, "mu_2": 0.96, "I0": 0.6}

    def full(p):
        values = dict(zip(free, p))
        values[fixed] = value
        return values["mu_s"], values["mu_2"], values["I0"]

    def resid(p):
        return curve(full(p), x) - y

    lower = {"mu_s": 0.0, "mu_2": 0.0, "I0": 1e-4}
    upper = {"mu_s": 2.0, "mu_2": 5.0, "I0": 100.0}
    sol = least_squares(resid, [start[n] for n in free], bounds=([lower[n] for n in free], [upper[n] for n in free]))
    params = full(sol.x)
    return params, float(np.sqrt(np.mean(resid(sol.x) ** 2)))


def analyse(runs_dir: Path, n_bootstrap: int, seed: int, compare: list[tuple[float, float, float]]) -> dict:
    runs = finished_runs(runs_dir)
    if not runs:
        raise SystemExit(f"error: {runs_dir}: no run directory with profiles.nc")
    points = collect_points(runs)
    fit = fit_points(points, range_=RANGE, inertial="dry", phi_max=PHI_MAX, n_bootstrap=n_bootstrap, seed=seed,
                     keep_samples=True)
    samples = fit.pop("bootstrap_samples")
    fit.pop("bootstrap_design", None)
    names = ("mu_s", "mu_2", "I0")
    matrix = np.vstack([np.asarray(samples[n], dtype=float) for n in names])
    ok = np.all(np.isfinite(matrix), axis=0)
    corr = np.corrcoef(matrix[:, ok])

    x = points.I_dry
    keep = np.isfinite(x) & (x >= RANGE[0]) & (x <= RANGE[1]) & np.isfinite(points.mu) & np.isfinite(points.phi)
    x, y = x[keep], points.mu[keep]
    best = (fit["mu_s"], fit["mu_2"], fit["I0"])
    best_curve = curve(best)
    best_rms = float(np.sqrt(np.mean((curve(best, x) - y) ** 2)))

    profiles = {}
    for name, values in (("I0", (0.4, 0.5, 0.588, 0.69, 0.8, 1.0, 1.2)), ("mu_s", (0.30, 0.31, 0.32, 0.33, 0.34, 0.35, 0.36))):
        rows = []
        for value in values:
            params, rms = fit_with_fixed(x, y, name, value)
            rows.append({"fixed": name, "value": value, "mu_s": params[0], "mu_2": params[1], "I0": params[2],
                         "rms": rms, "rms_increase": rms - best_rms,
                         "max_curve_change": float(np.max(np.abs(curve(params) - best_curve)))})
        profiles[name] = rows

    sets = {"ours (converged fit)": best, "paper": (PAPER_BEDLOAD.mu_s, PAPER_BEDLOAD.mu_2, PAPER_BEDLOAD.i0)}
    for triple in compare:
        sets[f"{triple[0]:g}, {triple[1]:g}, {triple[2]:g}"] = triple
    curves = {}
    for label, params in sets.items():
        diff = curve(params) - best_curve
        curves[label] = {"params": list(map(float, params)), "max_abs_diff": float(np.max(np.abs(diff))),
                         "rms_on_points": float(np.sqrt(np.mean((curve(params, x) - y) ** 2))),
                         "diff_at": {f"{i:g}": float(curve(params, np.array([i]))[0] - curve(best, np.array([i]))[0])
                                     for i in (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)}}
    return {"runs_dir": str(runs_dir), "n_runs": len(runs), "n_points": int(x.size), "n_bootstrap": n_bootstrap,
            "fit": {n: fit[n] for n in names} | {f"{n}_ci": fit[f"{n}_ci"] for n in names},
            "best_rms": best_rms, "bootstrap_correlation": {f"{a}/{b}": float(corr[i, j]) for i, a in enumerate(names)
                                                             for j, b in enumerate(names) if i < j},
            "profiles": profiles, "curves": curves}


def markdown(result: dict) -> str:
    fit = result["fit"]
    lines = [f"{result['n_runs']} runs, {result['n_points']} slices on I_dry in [1e-2, 3]; best fit mu_s "
             f"{fit['mu_s']:.3f} [{fit['mu_s_ci'][0]:.3f}, {fit['mu_s_ci'][1]:.3f}], mu_2 {fit['mu_2']:.3f} "
             f"[{fit['mu_2_ci'][0]:.3f}, {fit['mu_2_ci'][1]:.3f}], I0 {fit['I0']:.3f} "
             f"[{fit['I0_ci'][0]:.3f}, {fit['I0_ci'][1]:.3f}]; rms residual {result['best_rms']:.4f}.", "",
             "Bootstrap correlations (" + str(result["n_bootstrap"]) + " refits): "
             + ", ".join(f"{k} {v:+.2f}" for k, v in result["bootstrap_correlation"].items()) + ".", ""]
    for name, rows in result["profiles"].items():
        lines += [f"| {name} held at | mu_s | mu_2 | I0 | rms increase | largest curve change on [1e-2, 3] |",
                  "|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['value']:g} | {r['mu_s']:.3f} | {r['mu_2']:.3f} | {r['I0']:.3f} | "
                         f"{r['rms_increase']:.5f} | {r['max_curve_change']:.4f} |")
        lines.append("")
    lines += ["| parameters (mu_s, mu_2, I0) | curve - ours at I = 0.01 | 0.03 | 0.1 | 0.3 | 1 | 3 | largest | rms on the slices |",
              "|---|---|---|---|---|---|---|---|---|"]
    for label, c in result["curves"].items():
        d = c["diff_at"]
        lines.append(f"| {label} ({', '.join(f'{p:.3f}' for p in c['params'])}) | "
                     + " | ".join(f"{d[k]:+.3f}" for k in ("0.01", "0.03", "0.1", "0.3", "1", "3"))
                     + f" | {c['max_abs_diff']:.3f} | {c['rms_on_points']:.4f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs_dir", type=Path)
    parser.add_argument("--n-bootstrap", type=int, default=400)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--compare", action="append", default=[], help="mu_s,mu_2,I0 of a curve to compare")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--md", type=Path)
    args = parser.parse_args(argv)
    check_report_outputs(parser, args)
    compare = []
    for text in args.compare:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            parser.error(f"--compare {text!r}: three numbers mu_s,mu_2,I0 expected")
        if len(values) != 3:
            parser.error(f"--compare {text!r}: three numbers mu_s,mu_2,I0 expected")
        compare.append(values)
    result = analyse(args.runs_dir, args.n_bootstrap, args.seed, compare)
    report = markdown(result)
    write_report(report, result, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
