"""Monte Carlo and parameter campaigns: spec, sampling, kinds, Dask execution, storage, report.

Import the modules explicitly, e.g. ``from flexctl.campaign.spec import load_spec`` and
``from flexctl.campaign.execution import run_campaign``; see ``docs/campaigns.md``.
"""

__all__: list[str] = []
