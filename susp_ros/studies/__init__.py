"""Studies at scale: the Dask cluster and the map of runs (:mod:`.cluster`), the Parquet store
(:mod:`.store`), the sweep summary (:mod:`.summary`) and the robustness report (:mod:`.robustness`).
The runs themselves are :mod:`susp_ros.engine.study` (no Dask); the command line is
:mod:`susp_ros.apps.sweep`."""
