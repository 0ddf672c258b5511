"""Monte-Carlo campaigns: many drawn runs of one scenario, a crash-safe store, two backends.

A ``[campaign]`` table in a scenario file says how many runs to draw and from which
distributions (:mod:`~rabc.campaign.definition`). Backends: a local process pool (default;
every worker builds the loop once, in its initializer) or a Dask cluster
(``scheduler="tcp://host:8786"``; chunks of runs, every worker thread builds the loop once and
keeps it). Each finished run, certified, is committed to the SQLite store ``campaign.sqlite``
of the output folder (:mod:`~rabc.campaign.store`); a re-run skips what is there.
"""

from .backends import Backend
from .definition import CampaignDef, Distribution, campaign_def
from .record import RunRecord, RunStatus
from .report import rebuild_report
from .runner import CampaignSummary, campaign_options, execute, run_campaign
from .store import STORE_NAME, Store

__all__ = [
           "STORE_NAME",
           "Backend",
           "CampaignDef",
           "CampaignSummary",
           "Distribution",
           "RunRecord",
           "RunStatus",
           "Store",
           "campaign_def",
           "campaign_options",
           "execute",
           "rebuild_report",
           "run_campaign",
]
