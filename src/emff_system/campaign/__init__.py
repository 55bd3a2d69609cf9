"""Monte Carlo campaigns and gain sweeps on Dask distributed (docs/campaigns.md): :mod:`.spec` what
runs, :mod:`.worker` one sample, :mod:`.engine` the tasks, :mod:`.store` the Parquet rows,
:mod:`.report` the summary and plots, :mod:`.command` the command line."""
