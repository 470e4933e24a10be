"""bedload.campaign: sweeps of Euler-Lagrange runs on Dask, their summary table, resume and cost model.

    load_campaign(path)                          -> Campaign (validated; InputError on bad input)
    run_campaign(campaign, out, workers=None, scheduler=None, device=None, progress=None, log=None)
                                                 -> xarray.Dataset, dimension run (bedload.run_campaign)
    execute_campaign(campaign_file, out_dir, scheduler=None, workers=None, progress=None,
                     device=None, resources=None, archive=None) -> CampaignSummary (DIR/summary.csv)
    campaign_command(...)                        the body of `bedload campaign`
    estimate_campaign_cost(campaign, rows)       wall-time estimate from measured per-run costs
    archive.archive_campaign(dir, archive)       the finished runs' small outputs, kept to resume elsewhere

The campaign report (`bedload report`) is drawn by :mod:`bedload.plots.report`, above this package.

See docs/campaigns.md.
"""

from .commands import campaign_command, run_campaign, summary_dataset
from .cost import CostModel, estimate_campaign_cost, fit_cost_model
from .runner import CampaignSummary, execute_campaign, read_summary
from .spec import PARAMETERS, Campaign, RunSpec, load_campaign, parse_campaign

__all__ = ["load_campaign", "parse_campaign", "run_campaign", "execute_campaign", "campaign_command", "summary_dataset", "Campaign",
           "RunSpec", "CampaignSummary", "read_summary", "PARAMETERS", "CostModel", "fit_cost_model",
           "estimate_campaign_cost"]
