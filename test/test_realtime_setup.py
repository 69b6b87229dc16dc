"""Real-time practice asked for and reported (:mod:`susp_ros.ros.runtime.realtime`): a spinning thread
keeps the normal scheduler, the others get SCHED_FIFO where the machine permits it, and the one line
says what was got. Run in a child process, so that this one keeps its scheduling."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
from helpers import ROOT, cli_env

from susp_ros.ros.runtime.realtime import RealtimeSetup

CHILD = textwrap.dedent("""
    import json, os, threading
    from susp_ros.ros.runtime.realtime import RealtimeSetup
    stop = threading.Event()
    worker = threading.Thread(target=stop.wait)
    worker.start()
    setup = RealtimeSetup(PRIORITY, spinning=SPINNING)
    setup.apply()
    main = threading.get_native_id()
    policies = {("main" if t == main else "other"): os.sched_getscheduler(t)
                for t in map(int, os.listdir("/proc/self/task"))}
    print(json.dumps({"policies": policies, "fifo": os.SCHED_FIFO, "other": os.SCHED_OTHER,
                      "nice": os.getpriority(os.PRIO_PROCESS, main), "fifo_error": setup.fifo_error,
                      "nice_error": setup.nice_error, "line": setup.line("CPU 0")}))
    stop.set()
    worker.join()
""")


def _child(priority: int, spinning: bool) -> dict:
    code = CHILD.replace("PRIORITY", str(priority)).replace("SPINNING", str(spinning))
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=cli_env(), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="no SCHED_FIFO on this OS")
@pytest.mark.parametrize("spinning", [False, True], ids=["sleeping", "spinning"])
def test_fifo_for_the_threads_and_the_spinning_one_kept_normal(spinning):
    got = _child(10, spinning)
    if got["fifo_error"] is not None:  # not permitted here: nothing changed, and the line says why
        assert set(got["policies"].values()) == {got["other"]}, got
        assert f"SCHED_FIFO 10: {got['fifo_error']}" in got["line"]
        return
    assert got["policies"]["other"] == got["fifo"], got
    if spinning:
        assert got["policies"]["main"] == got["other"], got  # the loop that never sleeps: never FIFO
        assert got["nice"] == -20 or got["nice_error"], got
        assert "its DDS threads" in got["line"] and "normal scheduler" in got["line"]
    else:
        assert got["policies"]["main"] == got["fifo"], got
        assert "SCHED_FIFO 10 for every thread" in got["line"]


def test_priority_zero_asks_for_nothing_and_says_so():
    setup = RealtimeSetup(0, lock=False)
    setup.apply()
    assert setup.fifo_error is None and setup.lock_error is None
    assert setup.line("CPU 1") == "real time: SCHED_FIFO not asked for (rt_priority 0); memory not locked; CPU 1"


@pytest.mark.skipif(not hasattr(os, "SCHED_IDLE"), reason="no SCHED_IDLE on this OS")
def test_a_cpu_keeper_runs_at_idle_priority_on_its_cpu_and_stops():
    from susp_ros.ros.runtime.cpus import allowed_cpus
    from susp_ros.ros.runtime.realtime import CpuKeeper

    cpu = max(allowed_cpus())
    keeper = CpuKeeper(cpu)
    assert keeper.start() is None
    try:
        pid = keeper.proc.pid
        assert os.sched_getaffinity(pid) == {cpu}
        assert os.sched_getscheduler(pid) == os.SCHED_IDLE
    finally:
        keeper.stop()
    assert keeper.proc is None
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
