"""bedload.campaign: sweeps of Euler-Lagrange runs on Dask, their summary table, resume, and the report.

    load_campaign(path)                          -> Campaign (validated; InputError on bad input)
    run_campaign(campaign_file, out_dir, scheduler=None, workers=None, progress=None,
                 device=None, resources=None)    -> CampaignSummary (DIR/summary.csv)
    campaign_command(...), report_command(...)   the bodies of `bedload campaign` and `bedload report`
    estimate_campaign_cost(campaign, rows)       wall-time estimate from measured per-run costs

See docs/campaigns.md.
"""

from .commands import campaign_command, report_command
from .cost import CostModel, estimate_campaign_cost, fit_cost_model
from .runner import CampaignSummary, read_summary, run_campaign
from .spec import PARAMETERS, Campaign, RunSpec, load_campaign, parse_campaign

__all__ = ["load_campaign", "parse_campaign", "run_campaign", "campaign_command", "report_command", "Campaign",
           "RunSpec", "CampaignSummary", "read_summary", "PARAMETERS", "CostModel", "fit_cost_model",
           "estimate_campaign_cost"]
