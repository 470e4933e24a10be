"""The stress ratio at high inertial number, run by run (issue 32, item 4).

    python benchmarks/high_i_bins.py RUN_DIR [RUN_DIR ...] [--smoothing D ...] [--json OUT.json] [--md OUT.md]
    python benchmarks/high_i_bins.py --effects REF_RUN [REF_RUN ...] --factor LABEL=RUN_DIR [--factor ...] \
        [--json OUT.json] [--md OUT.md]

Each ``RUN_DIR`` holds a ``profiles.nc`` (a run, or a campaign's ``runs/<name>``). For each run and each
shear-rate estimate, the mean mu of its slices in the quarter-decade bins of I_dry (edges at whole quarter
decades, :func:`bedload.rheology.binning.bin_points`; the standard error over the run's one-diameter blocks),
beside the paper's own r2d6s2 run (30d x 30d, 300 s), whose bins issue 32 gives from an independent analysis
(P from the buoyant weight above, tau the granular shear stress, the shear rate from the solid velocity
smoothed over 1/3 d) that reproduces our own bins of the 15 converged runs within 0.01.

The shear-rate estimates: ``default`` (the analysis's: the least-squares slope of <v_x>^s over 1/3 d) and
each ``--smoothing D`` (a running mean of <v_x>^s over D diameters, then its gradient;
:func:`bedload.rheology.analysis.analyze_profiles`). The table gives each run's bins, the runs' mean and
their standard deviation (the run-to-run spread, the honest error of one run's high-I bins) and the paper's
run minus the runs' mean in units of their combined error. One run's honest error is the larger of the
runs' spread and the median block standard error of one run's bin; the mean's is that over sqrt(runs); the
paper's run's is taken as ours scaled by sqrt(cell area x averaging time), 20d/40 s against 30d/300 s
(:data:`PAPER_RUN_ERROR_SCALE`, 0.24), since the issue gives no error for it.

``--effects``: the effect of each factor on mu at I_dry = 0.3, 1 and 2 (:data:`EFFECT_AT`; the slices in the
quarter-decade bin centred on each, [I 10^(-1/8), I 10^(1/8))). The reference runs are replicas of one set-up
(seeds); each ``--factor`` run is that set-up with one factor changed. Effect = the factor run's bin mean
minus the replicas' mean, with the error sqrt(sd^2 + sd^2 / n): sd the run-to-run standard deviation of the
replicas' bin means (or the median block error of one run's bin, if larger), n the number of replicas.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from report_outputs import check_report_outputs, write_report

from bedload.rheology.analysis import analyze_run
from bedload.rheology.binning import bin_points

#: the paper's r2d6s2 run through the independent analysis of issue 32: quarter-decade bin -> mu
PAPER_RUN = {0.013: 0.332, 0.042: 0.385, 0.13: 0.468, 0.42: 0.611, 0.75: 0.707, 1.3: 0.813}
#: the quarter-decade bin index (floor(4 log10 I)) of each of the issue's bins
BIN_OF = {i: math.floor(4 * math.log10(i) + 1e-9) for i in PAPER_RUN}
MIN_PHI = 0.05
#: the paper's run (30d x 30d, 300 s) against ours (20d x 20d, 40 s): the error of a bin mean scales as
#: 1/sqrt(cell area x averaging time), so the paper's single run is this many of our single-run errors
PAPER_RUN_ERROR_SCALE = math.sqrt(20 * 20 * 40 / (30 * 30 * 300))
#: the inertial numbers at which --effects gives each factor's effect on mu (issue 32 item 4)
EFFECT_AT = (0.3, 1.0, 2.0)


def run_bins(run: Path, smoothing: float | None) -> dict:
    """{quarter-decade bin index: (mean mu, stderr, number of slices)} of one run's slices (phi >= 0.05)."""
    options = {} if smoothing is None else {"shear_smoothing": smoothing}
    ds = analyze_run(run, **options)
    x, mu, phi, z = (ds[k].values.astype(float) for k in ("I_dry", "mu", "phi", "z"))
    ok = np.isfinite(x) & (x > 0) & np.isfinite(mu) & np.isfinite(phi) & (phi >= MIN_PHI)
    d = float(ds.attrs["diameter"])
    bins = bin_points(x[ok], mu[ok], phi[ok], np.floor(z[ok] / d).astype(int), 4)
    out = {}
    for i_mean, m, s, n in zip(bins["I"], bins["mu"], bins["mu_stderr"], bins["n"]):
        out[math.floor(4 * math.log10(i_mean) + 1e-9)] = (float(m), float(s), int(n))
    return {"shields": float(ds.attrs.get("shields", math.nan)) if "shields" in ds.attrs else math.nan, "bins": out}


def centred_bins(run: Path, centres=EFFECT_AT) -> dict:
    """{centre: (mean mu, block stderr, number of slices)} of one run's slices (phi >= 0.05) whose I_dry lies in
    the quarter-decade bin centred on each of ``centres``: :func:`bin_points` on I_dry shifted by
    10^(1/8) / centre, whose bin 0 is then [centre 10^(-1/8), centre 10^(1/8)). Centres with fewer slices
    than a bin needs are left out."""
    ds = analyze_run(run)
    x, mu, phi, z = (ds[k].values.astype(float) for k in ("I_dry", "mu", "phi", "z"))
    ok = np.isfinite(x) & (x > 0) & np.isfinite(mu) & np.isfinite(phi) & (phi >= MIN_PHI)
    blocks = np.floor(z[ok] / float(ds.attrs["diameter"])).astype(int)
    out = {}
    for centre in centres:
        shifted = x[ok] * 10.0 ** 0.125 / centre
        bins = bin_points(shifted, mu[ok], phi[ok], blocks, 4)
        for i_mean, m, se, n in zip(bins["I"], bins["mu"], bins["mu_stderr"], bins["n"]):
            if math.floor(4 * math.log10(i_mean) + 1e-9) == 0:
                out[centre] = (float(m), float(se), int(n))
    return out


def effects(references: list[Path], factors: dict[str, Path], centres=EFFECT_AT) -> dict:
    """Each factor's effect on mu at ``centres`` against the replicas ``references`` (see the module's text)."""
    ref = {run.name: centred_bins(run, centres) for run in references}
    per_factor = {label: centred_bins(run, centres) for label, run in factors.items()}
    rows = []
    for c in centres:
        values = [b[c][0] for b in ref.values() if c in b]
        errors = [b[c][1] for b in ref.values() if c in b]
        mean = float(np.mean(values)) if values else math.nan
        spread = float(np.std(values, ddof=1)) if len(values) > 1 else math.nan
        typical = float(np.median(errors)) if errors else math.nan
        single = max(spread, typical) if len(values) > 1 else typical
        error = single * math.sqrt(1.0 + 1.0 / len(values)) if values else math.nan
        row = {"I_dry": c, "replicas": {n: b.get(c, (math.nan,))[0] for n, b in ref.items()}, "reference_mean": mean,
               "replica_sd": spread, "typical_run_stderr": typical, "effect_error": error, "factors": {}}
        for label, b in per_factor.items():
            value = b.get(c, (math.nan,))[0]
            row["factors"][label] = {"mu": value, "effect": value - mean, "in_errors": (value - mean) / error}
        rows.append(row)
    return {"centres": list(centres), "references": [str(r) for r in references],
            "factors": {k: str(v) for k, v in factors.items()}, "rows": rows}


def effects_markdown(result: dict) -> str:
    rows = result["rows"]
    labels = list(result["factors"])
    lines = ["| I_dry | replicas' mu | replica sd | " + " | ".join(labels) + " |",
             "|---|---|---|" + "---|" * len(labels)]
    for r in rows:
        cells = [f"{r['factors'][k]['effect']:+.3f} +- {r['effect_error']:.3f}" for k in labels]
        lines.append(f"| {r['I_dry']:g} | {r['reference_mean']:.3f} (n = {len(r['replicas'])}) | "
                     f"{r['replica_sd']:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def study(runs: list[Path], smoothings: list[float | None]) -> dict:
    result = {"paper_run": PAPER_RUN, "estimates": {}}
    for smoothing in smoothings:
        label = "default" if smoothing is None else f"smoothed over {smoothing:g} d"
        per_run = {run.name: run_bins(run, smoothing) for run in runs}
        rows = []
        for i_paper, paper_mu in PAPER_RUN.items():
            k = BIN_OF[i_paper]
            values = [r["bins"][k][0] for r in per_run.values() if k in r["bins"]]
            errors = [r["bins"][k][1] for r in per_run.values() if k in r["bins"]]
            mean = float(np.mean(values)) if values else math.nan
            spread = float(np.std(values, ddof=1)) if len(values) > 1 else math.nan
            typical = float(np.median(errors)) if errors else math.nan
            single = max(spread, typical) if len(values) > 1 else typical      # one run's honest error
            se = single / math.sqrt(len(values))
            combined = math.hypot(se, PAPER_RUN_ERROR_SCALE * single)
            rows.append({"I_dry": i_paper, "runs": {name: r["bins"].get(k, (math.nan,))[0] for name, r in per_run.items()},
                         "run_stderr": {name: r["bins"].get(k, (0, math.nan))[1] for name, r in per_run.items()},
                         "mean": mean, "spread": spread, "typical_run_stderr": typical, "single_run_error": single,
                         "mean_stderr": se, "combined_error": combined,
                         "paper_run": paper_mu, "paper_minus_mean": paper_mu - mean,
                         "paper_minus_mean_in_errors": (paper_mu - mean) / combined})
        result["estimates"][label] = rows
    return result


def markdown(result: dict) -> str:
    lines = []
    for label, rows in result["estimates"].items():
        names = list(rows[0]["runs"])
        lines += [f"Shear rate: {label}.", "",
                  "| I_dry | " + " | ".join(names) + " | mean | run-to-run sd | paper's run | paper - mean | combined error | in errors |",
                  "|---|" + "---|" * (len(names) + 6)]
        for r in rows:
            cells = [f"{r['runs'][n]:.3f} +- {r['run_stderr'][n]:.3f}" for n in names]
            lines.append(f"| {r['I_dry']:g} | " + " | ".join(cells) + f" | {r['mean']:.3f} | {r['spread']:.3f} | "
                         f"{r['paper_run']:.3f} | {r['paper_minus_mean']:+.3f} | {r['combined_error']:.3f} | "
                         f"{r['paper_minus_mean_in_errors']:+.1f} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path)
    parser.add_argument("--effects", nargs="+", type=Path, metavar="REF_RUN",
                        help="replicas of the reference set-up: give each --factor's effect on mu at I_dry 0.3, 1, 2")
    parser.add_argument("--factor", action="append", default=[], metavar="LABEL=RUN_DIR",
                        help="with --effects: a run of the reference set-up with one factor changed (repeatable)")
    parser.add_argument("--smoothing", type=float, action="append", default=[],
                        help="also a running mean of <v_x>^s over this many diameters (repeatable)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--md", type=Path)
    args = parser.parse_args(argv)
    factors = {}
    for item in args.factor:
        label, sep, run = item.partition("=")
        if not sep or not label or not run:
            parser.error(f"--factor: expected LABEL=RUN_DIR, got {item!r}")
        factors[label] = Path(run)
    if args.effects is None and (factors or not args.runs):
        parser.error("give RUN_DIRs, or --effects REF_RUN ... with --factor LABEL=RUN_DIR")
    if args.effects is not None and (args.runs or not factors):
        parser.error("--effects takes its reference runs after it and one --factor or more, and no other RUN_DIR")
    for run in [*args.runs, *(args.effects or []), *factors.values()]:
        if not (run / "profiles.nc").is_file():
            parser.error(f"{run}: no profiles.nc")
    check_report_outputs(parser, args)
    if args.effects is not None:
        result = effects(args.effects, factors)
        report = effects_markdown(result)
    else:
        result = study(args.runs, [None, *args.smoothing])
        report = markdown(result)
    write_report(report, result, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
