"""A two-run campaign from Python: the same small bed at two target Shields numbers, run in parallel on
a local Dask cluster (each run holds its target: the Euler-Euler model's water depth is the first guess,
the run's spin-up moves the free surface until theta holds it), then Qs*(theta) of the runs against the EE
prediction.

    python examples/python/campaign.py [OUT]           (default OUT = out/examples/campaign)

Writes: campaign/summary.csv, campaign/runs/theta0.15/profiles.nc, campaign/runs/theta0.30/profiles.nc,
        qs_vs_shields.png
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import bedload  # noqa: E402


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)

    campaign = {
        "name": "two_runs",
        "description": "4d x 4d cell, 3 mobile layers, target theta 0.15 and 0.3",
        "run_name": "theta{shields:.2f}",
        "base": {
            "name": "small",
            "channel": {"cell_length": 4, "cell_width": 4, "mobile_layers": 3},
            "numerics": {"max_spinup_duration": "6 s", "averaging_duration": "1 s", "sample_period": "0.05 s",
                         "block_duration": "0.5 s", "checkpoint_period": "1 s", "seed": 1,
                         # the Shields controller of a short example: 0.25 s batches, 5 % tolerance
                         "shields_window": "0.25 s", "burst_check_start": "0.25 s", "shields_tolerance": 0.05,
                         "steady_window": "0.5 s"},
        },
        "product": {"shields": [0.15, 0.3]},
    }
    summary = bedload.run_campaign(campaign, out / "campaign", workers=2)   # xarray Dataset, dimension run
    for run in summary["run"].values:
        r = summary.sel(run=run)
        print(f"  {run}: {str(r['status'].values)}, theta = {float(r['shields']):.3f} (target "
              f"{float(r['shields_target']):.2f}, EE {float(r['ee_shields']):.3f}), Qs* = {float(r['qs_star']):.3f}, "
              f"water depth {float(r['water_depth_d']):.2f} d, {float(r['wall_time_s']):.1f} s")

    fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
    ax.errorbar(summary["shields"], summary["qs_star"], xerr=summary["shields_stderr"],
                yerr=summary["qs_star_stderr"], fmt="o", label="EL runs")
    ax.plot(summary["ee_shields"], summary["ee_qs_star"], "s", mfc="none", label="EE prediction")
    ax.set(xlabel="Shields number θ", ylabel="Einstein number Qs*", title=f"campaign {campaign['name']}")
    ax.legend()
    fig.savefig(out / "qs_vs_shields.png", dpi=100)
    print(f"wrote {out / 'campaign'}/ and {out / 'qs_vs_shields.png'}")


if __name__ == "__main__":      # the Dask workers are new processes that import this file
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/campaign"))
