"""Sweeps at scale: every (scenario, controller, parameter values) of a grid, on a Dask cluster.

    python -m susp_ros.sweep --scenarios S1,S2 --controllers C1,C2 --set KEY=V1,V2 [--set ...]
                             [--duration D] [--config F] --out FILE.parquet
                             [--scheduler tcp://host:port | --workers N] [--batch N]
    python -m susp_ros.sweep --study STUDY.yaml [--duration D] [--config F] --out FILE.parquet [...]
    python -m susp_ros.sweep report FILE.parquet [--out DIR]

The product of the lists runs in batches (one Dask task each) on a local ``dask.distributed``
cluster of processes bound to 127.0.0.1, one thread each, sized to the cores (``--workers``),
or unchanged on an existing cluster (``--scheduler``; its scheduler and its workers need this
package and its requirements, checked before any work). One row per run goes to the Parquet
file (:mod:`susp_ros.engine.study` says which columns); a run that fails is a row with its
error. Dask reschedules the tasks of a worker that dies. Ctrl-C cancels the tasks, closes the
cluster and writes nothing (exit 130).

A study file (``--study``, e.g. ``config/studies/robustness.yaml``) names the same grid in YAML:
``controllers`` and named ``grids``, each with ``scenarios`` and/or ``roads`` (ISO 8608
``classes`` x ``seeds``) and ``set`` (params keys and their values); the study's runs are its
grids' products one after the other, rows as above (:func:`susp_ros.engine.study.study_specs`).

``report`` writes ``sweep.md`` and plots: each headline metric against each swept value per
controller, and comfort (Wk RMS) against road holding (dynamic tire load) per controller; for a
study with road cases and a passive run also the robustness report (:mod:`~susp_ros.sweep.robustness`:
every controller against passive case by case, ``robustness.md``, ``summary.json``, plots).

The modules: :mod:`~susp_ros.sweep.command` (the command line), :mod:`~susp_ros.sweep.cluster`
(Dask: the local cluster, the check of an existing one, the map of the runs),
:mod:`~susp_ros.sweep.store` (the Parquet file), :mod:`~susp_ros.sweep.summary` (``sweep.md``
and its plots) and :mod:`~susp_ros.sweep.robustness` (the robustness report).
The runs themselves are :mod:`susp_ros.engine.study` (no Dask).
"""
