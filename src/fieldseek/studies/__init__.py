"""Studies over many episodes: strategy comparisons, sweeps, their statistics and reports.

They sit above the episode core (:mod:`fieldseek.experiment`) and run episodes through
:func:`~fieldseek.experiment.runner.run_episode` only, in this process, a pool or Dask.
"""
