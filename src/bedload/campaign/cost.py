"""Wall-time estimates of campaigns from the measured cost of runs already made.

Each finished run records (``RUN/status.json``) its particle count N, its DEM steps S (so N S
particle-steps) and the wall time its time loop took. The cost model is

    wall = c_step * S + c_particle_step * N * S

fitted by non-negative least squares on the measured runs: c_step holds what does not grow with N (the
fluid solve and sampling per coupling period, kernel launches, Python), c_particle_step the DEM work.
When the measured runs span less than a factor 1.5 in N the two cannot be told apart and the model is
c_particle_step = mean(wall / (N S)), c_step = 0: all the overhead of small runs is charged per
particle-step, so the estimate for large runs is an upper bound (flagged ``upper_bound``).

A campaign's runs are then costed with N = mobile grains + fixed bottom grains (1.18 per d^2 of cell,
measured on 4d to 8d cells: 1.13-1.19) and S = (max_spinup_duration +
averaging_duration) / dt_DEM (steady state usually comes before the longest spin-up: another upper
bound), and scheduled longest first on the given number of single-core workers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

BOTTOM_GRAINS_PER_D2 = 1.18


@dataclass
class CostModel:
    c_step: float                 # wall s per DEM step, independent of N
    c_particle_step: float        # wall s per particle-step
    runs: list[str] = field(default_factory=list)
    upper_bound: bool = False
    n_range: tuple[int, int] = (0, 0)

    def wall(self, particles: float, steps: float) -> float:
        return self.c_step * steps + self.c_particle_step * particles * steps

    @property
    def particle_steps_per_second(self) -> float:
        return 1.0 / self.c_particle_step if self.c_particle_step > 0 else math.inf


def fit_cost_model(rows) -> CostModel:
    """Fit the cost model on summary/status rows with ``particles``, ``particle_steps`` and a wall time
    (``sim_wall_time_s``, else ``wall_time_s``). Raises ValueError without usable rows."""
    names, n, s, w = [], [], [], []
    for row in rows:
        try:
            particles = float(row["particles"])
            psteps = float(row["particle_steps"])
            wall = float(row.get("sim_wall_time_s") or row["wall_time_s"])
        except (KeyError, TypeError, ValueError):
            continue
        if particles > 0 and psteps > 0 and wall > 0:
            names.append(str(row.get("name", "")))
            n.append(particles)
            s.append(psteps / particles)
            w.append(wall)
    if not names:
        raise ValueError("no finished run with a measured wall time and particle-step count")
    n, s, w = map(np.asarray, (n, s, w))
    n_range = (int(n.min()), int(n.max()))
    if n.max() / n.min() >= 1.5 and len(names) >= 2:
        from scipy.optimize import nnls

        a = np.stack([s, n * s], axis=1)
        scale = np.array([1.0 / s.mean(), 1.0 / (n * s).mean()])
        coef, _ = nnls(a * scale, w)
        coef = coef * scale
        if coef[1] > 0:
            return CostModel(float(coef[0]), float(coef[1]), names, False, n_range)
    return CostModel(0.0, float(np.mean(w / (n * s))), names, True, n_range)


def run_size(case) -> tuple[int, float]:
    """(particles, DEM steps) of a case run to the end of its longest spin-up plus its averaging."""
    derived = case.derived()
    lx, ly = case.channel.cell_length, case.channel.cell_width
    particles = derived.mobile_particles + int(round(BOTTOM_GRAINS_PER_D2 * lx * ly))
    n = case.numerics
    periods = round((n.max_spinup_duration + n.averaging_duration) / n.fluid_period)
    steps_per_period = math.ceil(n.fluid_period / derived.dem_time_step - 1e-9)
    return particles, float(periods * steps_per_period)


def schedule_longest_first(costs, workers: int) -> float:
    """Makespan of running ``costs`` on ``workers`` single-core workers, longest first."""
    loads = [0.0] * max(1, workers)
    for c in sorted(costs, reverse=True):
        i = int(np.argmin(loads))
        loads[i] += c
    return max(loads)


def estimate_campaign_cost(campaign, model: CostModel, workers: int = 1) -> dict:
    """Per-run and total estimates (s) of a campaign (:class:`bedload.campaign.spec.Campaign`).

    Runs with a Shields target use the base case's water depth: the depth changes the fluid column only,
    not N or the DEM step."""
    runs = []
    for spec in campaign.runs:
        particles, steps = run_size(spec.case)
        runs.append({"name": spec.name, "particles": particles, "steps": steps,
                     "particle_steps": particles * steps, "wall_s": model.wall(particles, steps)})
    costs = [r["wall_s"] for r in runs]
    return {"runs": runs, "core_seconds": float(sum(costs)), "workers": workers,
            "wall_s": schedule_longest_first(costs, workers), "model": model}


def cost_record(rows, campaign=None, workers: int | None = None) -> dict:
    """A JSON-ready record of the cost of a campaign for the report: the model fitted on the finished
    ``rows`` (summary rows), what the tasks measured, and the estimate of ``campaign`` (all its runs, one
    attempt each) on ``workers`` (default: os.cpu_count()) single-core workers. Raises ValueError when no
    row is usable."""
    import os

    model = fit_cost_model(rows)
    done = [r for r in rows if str(r.get("status")) == "done"]
    task_s = 0.0
    for r in done:
        try:
            task_s += float(r.get("wall_time_s") or 0.0)
        except (TypeError, ValueError):
            pass
    record = {"model": {"c_step": model.c_step, "c_particle_step": model.c_particle_step, "runs": model.runs,
                        "upper_bound": model.upper_bound, "n_range": list(model.n_range),
                        "particle_steps_per_second": model.particle_steps_per_second},
              "measured": {"runs": len(done), "core_hours": task_s / 3600.0}}
    if campaign is not None:
        est = estimate_campaign_cost(campaign, model, workers or os.cpu_count() or 1)
        record["estimate"] = {"core_seconds": est["core_seconds"], "wall_s": est["wall_s"],
                              "workers": est["workers"],
                              "runs": [{k: r[k] for k in ("name", "particles", "steps", "wall_s")} for r in est["runs"]]}
    return record


def write_campaign_cost(campaign_dir, workers: int | None = None) -> dict | None:
    """Fit the cost model on ``DIR/summary.csv``, estimate the campaign of ``DIR/campaign.toml`` with it and
    write ``DIR/cost.json`` (atomic); returns the record, or None when no finished run has a measured cost
    (then nothing is written). The report reads this file: the campaign side owns the cost model."""
    import csv
    import json
    from pathlib import Path

    from bedload.io.atomic import write_text

    campaign_dir = Path(campaign_dir)
    try:
        with open(campaign_dir / "summary.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
    except OSError:
        return None
    campaign = None
    try:
        from .spec import load_campaign

        campaign = load_campaign(campaign_dir / "campaign.toml")
    except Exception:  # a copied campaign file whose base case is a relative path: no estimate
        campaign = None
    try:
        record = cost_record(rows, campaign, workers)
    except ValueError:
        return None
    write_text(campaign_dir / "cost.json", json.dumps(record, indent=2, default=float) + "\n")
    return record


__all__ = ["CostModel", "fit_cost_model", "estimate_campaign_cost", "run_size", "schedule_longest_first",
           "cost_record", "write_campaign_cost"]
