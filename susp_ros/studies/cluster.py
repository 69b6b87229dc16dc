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
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from susp_ros.engine import study
from susp_ros.errors import UserError

#: The module every task imports (where :func:`~susp_ros.engine.study.run_batch` lives).
TASK_MODULE = study.run_batch.__module__


def connect(address: str, timeout_s: float = 20.0, module: str = TASK_MODULE):
    """A ``distributed.Client`` of the scheduler at ``address`` whose scheduler and workers can run
    the tasks of ``module`` (default the sweep's).

    Raises
    ------
    UserError
        The scheduler cannot be reached, or it or one of its workers cannot import
        ``module`` (one line, see :func:`cluster_problem`).
    """
    from distributed import Client

    try:
        client = Client(address, timeout=f"{timeout_s:g}s")
    except OSError as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        problem = cluster_problem(client, module)
    except BaseException:
        client.close()
        raise
    if problem is not None:
        client.close()
        raise UserError(f"--scheduler {address}: {problem}")
    return client


def cluster_problem(client, module: str = TASK_MODULE) -> str | None:
    """What keeps ``client``'s cluster from running the tasks of ``module`` (default the sweep's),
    in one line, or None.

    The scheduler and every worker connected now import ``module`` (with it this package and its
    requirements); the first import error of each side is named.
    """
    problems = []
    try:
        client.run_on_scheduler(importlib.import_module, module)
    except Exception as exc:  # the scheduler's ImportError, raised again here
        problems.append(f"the scheduler cannot import {module} ({_reason(exc)})")
    results = client.run(importlib.import_module, module, on_error="return")
    failed = {worker: r for worker, r in results.items() if isinstance(r, BaseException)}
    if failed:
        first = _reason(next(iter(failed.values())))
        problems.append(f"{len(failed)} of {len(results)} workers cannot import {module} "
                        f"({', '.join(sorted(failed))}: {first})")
    if not problems:
        return None
    need = "the scheduler and every worker need susp_ros and its requirements (installed, or on their PYTHONPATH)"
    return f"{'; '.join(problems)}: {need}"


def _reason(exc: BaseException) -> str:
    """An exception's message, or its type's name when it has none (the command line makes it one line)."""
    return str(exc) or type(exc).__name__


def local_cluster(n_workers: int, worker_ttl: str | None = None):
    """A LocalCluster of processes on 127.0.0.1 only, one thread each, no dashboard (the scheduler still
    serves its small HTTP endpoint, /health and the like, on 127.0.0.1). ``worker_ttl`` (e.g. ``"24h"``):
    how long the scheduler waits for a silent worker's heartbeat (default Dask's, 5 minutes)."""
    from distributed import LocalCluster

    extra = {} if worker_ttl is None else {"scheduler_kwargs": {"worker_ttl": worker_ttl}}
    with warnings.catch_warnings():  # another cluster holds 8787: this one takes a free port (no warning)
        warnings.filterwarnings("ignore", message=r"Port \d+ is already in use", category=UserWarning)
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address=None, worker_dashboard_address=None, silence_logs=logging.ERROR,
                            **extra)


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


def map_calls(client, fn, calls: Sequence[tuple], on_result: Callable[[int, Any], None],
              time_limit_s: float | None = None, on_error: Callable[[int, BaseException], None] | None = None) -> int:
    """``fn(*call)`` for each of ``calls`` as one task each on ``client``'s cluster, submitted in
    order (the scheduler starts them in that order); ``on_result(index, result)`` as each finishes;
    a task that raised (or whose workers died, ``KilledWorker``) goes to ``on_error(index, exception)``
    (raised here when there is none).

    After ``time_limit_s`` what has not finished is cancelled (a running task's worker keeps
    computing it until the cluster closes) and the count of finished calls is returned. Ctrl-C
    (KeyboardInterrupt) cancels what is left before it propagates.
    """
    from distributed import as_completed

    futures = [client.submit(fn, *call, pure=False, key=f"susp-call-{i}-{os.getpid()}-{time.monotonic_ns()}")
               for i, call in enumerate(calls)]
    index = {f.key: i for i, f in enumerate(futures)}
    done = 0
    deadline = None if time_limit_s is None else time.monotonic() + time_limit_s
    try:
        pending = as_completed(futures, timeout=None if deadline is None else max(0.0, deadline - time.monotonic()))
        for fut in pending:
            try:
                result = fut.result()
            except Exception as exc:
                if on_error is None:
                    raise
                on_error(index[fut.key], exc)
            else:
                on_result(index[fut.key], result)
            done += 1
    except TimeoutError:
        client.cancel([f for f in futures if not f.done()])
    except BaseException:
        client.cancel(futures)
        raise
    return done
