"""The bodies of ``bedload campaign CAMPAIGN.toml --out DIR [--scheduler ADDRESS] [--workers N]
[--device cpu|cuda]`` and ``bedload report DIR``. Both raise InputError (one line) for bad input before
anything is written."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from bedload.errors import InputError


def campaign_command(campaign_file: Path, out: Path, scheduler: str | None = None, workers: int | None = None,
                     device: str | None = None,
                     progress: Callable[[int, int, dict[str, Any]], None] | None = None,
                     echo: Callable[[str], None] | None = None):
    """Validate, run the campaign, print one line per finished run through ``echo``; returns the summary.

    ``progress(done, total, row)`` is the per-run callback (the CLI drives a rich bar with it)."""
    from .runner import run_campaign
    from .spec import load_campaign

    campaign = load_campaign(campaign_file)          # InputError before anything is written
    if device is not None and device not in ("cpu", "cuda"):
        raise InputError(f"--device: must be cpu or cuda (got {device!r})")
    if workers is not None and workers < 1:
        raise InputError(f"--workers: must be >= 1 (got {workers})")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a directory")
    if echo:
        echo(f"campaign {campaign.name}: {len(campaign.runs)} runs -> {out}")

    def on_run(done, total, row):
        if echo:
            line = f"[{done}/{total}] {row['name']}: {row['status']}"
            if row.get("status") == "done":
                line += (f"  theta = {row.get('shields', float('nan')):.3f} (target "
                         f"{row.get('shields_target') if row.get('shields_target') is not None else '-'})  "
                         f"Qs* = {row.get('qs_star', float('nan')):.3g} +- {row.get('qs_star_stderr', float('nan')):.2g}")
            elif row.get("error"):
                line += f"  {row['error']}"
            echo(line)
        if progress:
            progress(done, total, row)

    summary = run_campaign(campaign_file, out, scheduler=scheduler, workers=workers, progress=on_run, device=device)
    if echo:
        echo(f"{summary.done} done, {summary.failed} failed, {summary.pending} pending "
             f"({summary.skipped} were already complete); summary: {summary.path}")
    return summary


def report_command(campaign_dir: Path, echo: Callable[[str], None] | None = None) -> Path:
    """Build ``DIR/report/index.html``; returns its path. The cost model is fitted here, on the campaign
    side, written to ``DIR/cost.json`` and handed to the report."""
    from bedload.plots.report import build_report

    from .cost import write_campaign_cost

    campaign_dir = Path(campaign_dir)
    if not campaign_dir.is_dir():
        raise InputError(f"report: campaign directory '{campaign_dir}' does not exist")
    if not (campaign_dir / "summary.csv").is_file():
        raise InputError(f"report: {campaign_dir} has no summary.csv (not written by `bedload campaign`)")
    cost = write_campaign_cost(campaign_dir)
    path = build_report(campaign_dir, echo=echo, cost=cost)
    if echo:
        echo(f"report: {path}")
    return path


__all__ = ["campaign_command", "report_command"]
