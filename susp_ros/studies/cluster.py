"""Dask for the sweep: a local cluster on 127.0.0.1, an existing one checked before use, and the map
of the runs over either.

The tasks call :func:`susp_ros.engine.study.run_batch` with the parameters in each task. The scheduler
unpickles the task graph and the workers run it, so both must import that module: an existing
cluster (``--scheduler``) is asked first, and one that cannot is refused in one line naming the
side and the missing module, instead of Dask's "Error during deserialization of the task graph".
"""

from __future__ import annotations

import importlib
import logging
import os
import time

from susp_ros.engine import study
from susp_ros.errors import UserError

#: The module every task imports (where :func:`~susp_ros.engine.study.run_batch` lives).
TASK_MODULE = study.run_batch.__module__


def connect(address: str, timeout_s: float = 20.0):
    """A ``distributed.Client`` of the scheduler at ``address`` whose scheduler and workers can run
    the sweep's tasks.

    Raises
    ------
    UserError
        The scheduler cannot be reached, or it or one of its workers cannot import
        :data:`TASK_MODULE` (one line, see :func:`cluster_problem`).
    """
    from distributed import Client

    try:
        client = Client(address, timeout=f"{timeout_s:g}s")
    except OSError as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        problem = cluster_problem(client)
    except BaseException:
        client.close()
        raise
    if problem is not None:
        client.close()
        raise UserError(f"--scheduler {address}: {problem}")
    return client


def cluster_problem(client) -> str | None:
    """What keeps ``client``'s cluster from running the sweep's tasks, in one line, or None.

    The scheduler and every worker connected now import :data:`TASK_MODULE` (with it this
    package and its requirements); the first import error of each side is named.
    """
    problems = []
    try:
        client.run_on_scheduler(importlib.import_module, TASK_MODULE)
    except Exception as exc:  # the scheduler's ImportError, raised again here
        problems.append(f"the scheduler cannot import {TASK_MODULE} ({_reason(exc)})")
    results = client.run(importlib.import_module, TASK_MODULE, on_error="return")
    failed = {worker: r for worker, r in results.items() if isinstance(r, BaseException)}
    if failed:
        first = _reason(next(iter(failed.values())))
        problems.append(f"{len(failed)} of {len(results)} workers cannot import {TASK_MODULE} "
                        f"({', '.join(sorted(failed))}: {first})")
    if not problems:
        return None
    need = "the scheduler and every worker need susp_ros and its requirements (installed, or on their PYTHONPATH)"
    return f"{'; '.join(problems)}: {need}"


def _reason(exc: BaseException) -> str:
    """An exception's message, or its type's name when it has none (the command line makes it one line)."""
    return str(exc) or type(exc).__name__


def local_cluster(n_workers: int):
    """A LocalCluster of processes on 127.0.0.1 only, one thread each, no dashboard (the scheduler still
    serves its small HTTP endpoint, /health and the like, on 127.0.0.1)."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, worker_dashboard_address=None, silence_logs=logging.ERROR)


def map_runs(client, params, specs: list[dict], duration_s: float | None, batch: int,
             progress=None) -> list[dict]:
    """Rows of ``specs`` in their order, computed as tasks of ``batch`` runs on ``client``'s cluster.

    ``progress(done_runs, total_runs, failed_runs)`` after each task. Ctrl-C (KeyboardInterrupt)
    cancels what is left before it propagates.
    """
    from distributed import as_completed

    groups = study.batches(specs, batch)
    # params goes into each task itself, not scattered: a task whose worker dies is computed again
    # elsewhere, while scattered data lost with a worker cannot be (its tasks end "already forgotten")
    futures = [
        client.submit(study.run_batch, params, group, duration_s, pure=False,
                      key=f"susp-batch-{i}-{os.getpid()}-{time.monotonic_ns()}")
        for i, group in enumerate(groups)
    ]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[list[dict] | None] = [None] * len(futures)
    done = failed = 0
    try:
        for fut in as_completed(futures):
            rows = fut.result()
            results[index[fut.key]] = rows
            done += len(rows)
            failed += sum(r["error"] is not None for r in rows)
            if progress is not None:
                progress(done, len(specs), failed)
    except BaseException:
        client.cancel(futures)
        raise
    return [row for rows in results for row in rows]
