"""Robustness studies: sampled-data control, Monte Carlo, sweeps, on one machine or a
Dask cluster, with a resumable SQLite results store.

seeds          per-run seeds from (study seed, draw index)
spec           a study (points x draws x controllers) and how one run is built and run
builders       specs from command-line inputs (montecarlo, sweep, sampling)
store          the SQLite results store (one writer, read-only readers); load_study
executor       serial / process pool / Dask execution with retries and resume
worker         what a worker process runs; local workers die with the study process
study          the study folder, summaries; plots: its figures; replay: run k alone

Layer: ``manipctl.studies``, beside ``verification`` and ``envs`` (independent of both), above
the simulation layer; imports the core below it (``simulation``, ``batch``, ``engine``,
``scenario``, ``controllers``, ``output``, ``figures``, ``records``). Used by the paper's
robustness studies and tuning, the ``study`` commands and the facade (``load_study``).
"""
