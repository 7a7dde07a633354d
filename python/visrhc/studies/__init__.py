"""Studies of many runs: how often each method works, from where, and how fast.

- :mod:`visrhc.studies.grid`: the one grid runner of (variant × controller × desired motion) cells.
- :mod:`visrhc.studies.vary`: ``--vary`` specs of a sweep and their deterministic draws.
- :mod:`visrhc.studies.sweep`: Monte Carlo sweeps of one scenario.
- :mod:`visrhc.studies.campaign_spec`, :mod:`visrhc.studies.campaign`: random-start campaigns.
- :mod:`visrhc.studies.engine`: chunks of runs on Dask distributed; :mod:`visrhc.studies.store`:
  the manifest and one Parquet file per finished chunk, resume.
- :mod:`visrhc.studies.stats`: outcomes, Wilson intervals, quantiles: the one source of every
  study statistic; :mod:`visrhc.studies.campaign_report`: a campaign's summary files and figures.
"""
