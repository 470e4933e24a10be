"""Honest error bars (issue 20, item 4): the block standard error of the time means against the spread of
independent replicas of the same case.

    python benchmarks/error_bars.py CASE.toml --out DIR [--replicas 8] [--averaging 20] [--long 160]
                                    [--block 2 4 8] [--workers 2]

Runs ``--replicas`` replicas of the case (own seeds and beds, ``--averaging`` s each) and, with ``--long``,
one run of the first seed averaged ``--long`` s. For theta, Qs* and the profiles phi and vx_p inside the
moving layer it prints the replica-to-replica standard error of the mean beside the block standard error
the runs quote themselves (``V_stderr_block`` of the pooled file, i.e. the mean block error over sqrt(k)),
and their ratio; a ratio above 1 means the block method is optimistic. With ``--block`` the long run's time
series is re-blocked with those block lengths (s) to show where the block error stops growing.
Writes DIR/replicas/ (the pooled run), DIR/long/ and DIR/error_bars.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import xarray as xr

import bedload  # noqa: E402
from bedload.coarse import block_average


def moving_layer(profiles: xr.Dataset) -> np.ndarray:
    """Slices of the moving layer: 0.05 < phi < 0.5 (where Qs lives and the errors matter)."""
    phi = profiles["phi"].values
    return (phi > 0.05) & (phi < 0.5)


def ratios(pooled: xr.Dataset) -> dict:
    rows = {}
    for name in ("shields", "qs_star"):
        spread, block = float(pooled[name + "_stderr"]), float(pooled[name + "_stderr_block"])
        rows[name] = {"mean": float(pooled[name]), "replica_stderr": spread, "block_stderr": block,
                      "ratio": spread / block if block > 0 else math.nan}
    layer = moving_layer(pooled)
    for name in ("phi", "vx_p"):
        spread = pooled[name + "_stderr"].values[layer]
        block = pooled[name + "_stderr_block"].values[layer]
        good = np.isfinite(spread) & np.isfinite(block) & (block > 0)
        r = spread[good] / block[good]
        rows[name] = {"slices": int(good.sum()), "median_ratio": float(np.median(r)) if r.size else math.nan,
                      "ratio_q25": float(np.quantile(r, 0.25)) if r.size else math.nan,
                      "ratio_q75": float(np.quantile(r, 0.75)) if r.size else math.nan}
    return rows


def reblocked(timeseries: xr.Dataset, start: float, blocks_s: list[float], fluid_period: float) -> dict:
    out = {}
    t = timeseries["time"].values
    for name in ("shields", "qs_star"):
        x = timeseries[name].values[t > start]
        out[name] = {f"{b:g} s": float(block_average(x, max(1, int(round(b / fluid_period))))[1]) for b in blocks_s}
    return out


def replicas_reblocked(directory: Path, blocks_s: list[float], fluid_period: float) -> dict:
    """Each replica's averaged time series of theta and Qs* re-blocked with ``blocks_s`` (s): the mean block
    standard error over sqrt(k), beside the replica-to-replica standard error of the means (one value per
    fluid period, so the blocks here are of the per-period series, not of the profile samples)."""
    out = {}
    runs = sorted(directory.glob("replica_*"))
    for name in ("shields", "qs_star"):
        means, errors = [], {b: [] for b in blocks_s}
        for run in runs:
            with xr.open_dataset(run / "timeseries.nc", engine="h5netcdf") as ts:
                start = float(ts.attrs["averaging_start"])
                x = ts[name].values[ts["time"].values > start]
            means.append(x.mean())
            for b in blocks_s:
                errors[b].append(block_average(x, max(1, int(round(b / fluid_period))))[1])
        k = len(means)
        out[name] = {"replica_stderr": float(np.std(means, ddof=1) / math.sqrt(k)),
                     **{f"block {b:g} s": float(np.mean(errors[b]) / math.sqrt(k)) for b in blocks_s}}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("case", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--replicas", type=int, default=8)
    parser.add_argument("--averaging", type=float, default=20.0)
    parser.add_argument("--long", type=float, default=0.0)
    parser.add_argument("--block", type=float, nargs="*", default=[0.5, 1, 2, 4, 8])
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    case = bedload.load_case(args.case, **{"numerics.replicas": args.replicas,
                                           "numerics.averaging_duration": args.averaging})
    pooled, _ = bedload.run(case, args.out / "replicas", progress=False, workers=args.workers,
                            resume=(args.out / "replicas" / "case.toml").is_file())
    record = {"case": str(args.case), "replicas": args.replicas, "averaging_s": args.averaging,
              "block_duration_s": case.numerics.block_duration, "pooled": ratios(pooled),
              "replicas_reblocked": replicas_reblocked(args.out / "replicas", args.block, case.numerics.fluid_period)}
    if args.long > 0:
        long_case = case.with_updates(numerics={"replicas": 1, "averaging_duration": args.long})
        resume = (args.out / "long" / "checkpoint.npz").is_file() and not (args.out / "long" / "profiles.nc").is_file()
        profiles, timeseries = bedload.run(None if resume else long_case, args.out / "long", progress=False,
                                           resume=resume)
        start = float(profiles.attrs["averaging_start"])
        # the long run's block error, scaled to one replica's averaging and k replicas: comparable with the pool
        scale = math.sqrt(args.long / args.averaging) / math.sqrt(args.replicas)
        record["long"] = {name: {"mean": float(profiles[name]), "block_stderr": float(profiles[name + "_stderr"]),
                                 "block_stderr_scaled_to_pool": float(profiles[name + "_stderr"]) * scale}
                          for name in ("shields", "qs_star")}
        record["long_reblocked"] = reblocked(timeseries, start, args.block, case.numerics.fluid_period)
    (args.out / "error_bars.json").write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
