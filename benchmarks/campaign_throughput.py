"""Campaign throughput: the smoke campaign (examples/campaigns/smoke.toml) on 1 and 2 local workers, and the
wall time a full paper_realistic campaign would need on this machine, from the measured per-run costs.

    .venv/bin/python benchmarks/campaign_throughput.py [--workers 1 2] [--json out.json] [--sizes]

``--sizes`` also runs two smoke-like runs on larger cells (6d x 6d and 8d x 8d) so that the cost model can
separate the per-step overhead from the per-particle-step cost (docs/campaigns.md, "Cost"). Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "examples" / "campaigns" / "smoke.toml"
REALISTIC = ROOT / "examples" / "campaigns" / "paper_realistic.toml"

SIZES = """name = "sizes"
run_name = "size{cell_size:g}"
[base]
name = "sizes"
[base.particles]
diameter = "6 mm"
[base.channel]
mobile_layers = 3
water_depth = 10
[base.numerics]
max_spinup_duration = "0.5 s"
averaging_duration = "2 s"
sample_period = "0.05 s"
checkpoint_period = "1 s"
seed = 1
[product]
cell_size = [6, 8]
"""


def main():
    from bedload.campaign import execute_campaign, load_campaign
    from bedload.campaign.cost import estimate_campaign_cost, fit_cost_model

    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--json", type=Path)
    parser.add_argument("--sizes", action="store_true")
    args = parser.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="bedload-campaign-bench-"))
    records, rows = {}, []
    try:
        for n in args.workers:
            out = scratch / f"smoke_{n}"
            started = time.perf_counter()
            summary = execute_campaign(SMOKE, out, workers=n)
            wall = time.perf_counter() - started
            records[n] = {"wall_s": wall, "done": summary.done, "failed": summary.failed,
                          "run_wall_s": [r.get("wall_time_s") for r in summary.rows]}
            rows += summary.rows
            print(f"smoke campaign, {n} worker(s): {wall:.1f} s ({summary.done} done, {summary.failed} failed)")
        if 1 in records and 2 in records:
            ratio = records[1]["wall_s"] / records[2]["wall_s"]
            records["speedup_2_over_1"] = ratio
            print(f"speed-up 2 workers / 1 worker: {ratio:.2f}x (cores: {os.cpu_count()})")
        if args.sizes:
            path = scratch / "sizes.toml"
            path.write_text(SIZES)
            summary = execute_campaign(path, scratch / "sizes", workers=1)
            rows += summary.rows
            for r in summary.rows:
                print(f"  {r['name']}: {r.get('particles')} particles, {r.get('sim_wall_time_s', 0):.1f} s loop")
        model = fit_cost_model(rows)
        print(f"cost model: c_step = {model.c_step:.3g} s, c_particle_step = {model.c_particle_step:.3g} s "
              f"({model.particle_steps_per_second:.3g} particle-steps/s); N in {model.n_range}; "
              f"{'upper bound' if model.upper_bound else 'two-term fit'}")
        realistic = load_campaign(REALISTIC)
        for workers in (1, os.cpu_count() or 1):
            est = estimate_campaign_cost(realistic, model, workers=workers)
            print(f"paper_realistic ({len(est['runs'])} runs) on {workers} core(s): {est['wall_s'] / 86400:.1f} days "
                  f"({est['core_seconds'] / 3600:.0f} core-hours)")
        est = estimate_campaign_cost(realistic, model, workers=os.cpu_count() or 1)
        for r in est["runs"][:: 10]:
            print(f"  {r['name']}: N = {r['particles']}, {r['steps']:.3g} steps, {r['wall_s'] / 3600:.1f} h")
        records["cost_model"] = {"c_step": model.c_step, "c_particle_step": model.c_particle_step,
                                 "upper_bound": model.upper_bound, "n_range": model.n_range}
        records["paper_realistic"] = {"core_seconds": est["core_seconds"], "wall_s": est["wall_s"],
                                      "workers": est["workers"], "runs": est["runs"]}
        if args.json:
            args.json.write_text(json.dumps(records, indent=2, default=str))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
