"""CPU affinity of the graph's processes: the graph's plan, its rule, and pinning a process.

On a small machine the four nodes and the DDS threads under them compete for the same cores.
``auto`` gives the control loop (plant and controller, which take turns within a period) one
CPU and the recorder and the road another, so that recording never preempts the loop; measured
on the 2-core VM (docs/benchmarks.md). No rclpy here: the launch file and ``python -m
susp_ros.run`` plan with it, and each node pins itself from its ``cpu`` parameter.
"""

from __future__ import annotations

import os

__all__ = ["CPU_MODES", "allowed_cpus", "check_cpu", "graph_cpus", "pin_process"]

#: ``auto``: pin as :func:`graph_cpus` plans it (on 2 or more CPUs); ``off``: the OS places the nodes.
CPU_MODES = ("auto", "off")
# Which of the two CPUs each node of the graph gets under ``auto``.
_GROUPS = {"plant": 0, "controller": 0, "recorder": 1, "road": 1, "player": 1}


def allowed_cpus() -> frozenset[int]:
    """The CPUs this process may run on (empty where the OS cannot say)."""
    getter = getattr(os, "sched_getaffinity", None)
    return frozenset(getter(0)) if getter else frozenset()


def check_cpu(cpu: int) -> str | None:
    """Why ``cpu`` is not a usable ``cpu`` parameter here (None: it is; -1 = leave it to the OS)."""
    if cpu == -1:
        return None
    allowed = allowed_cpus()
    if not allowed:
        return "this OS does not let a process choose its CPU; leave it at -1"
    if cpu not in allowed:
        return f"CPU {cpu} is not one this process may use ({', '.join(map(str, sorted(allowed)))}), or -1"
    return None


def pin_process(cpu: int | set[int]) -> None:
    """Run every thread of this process (the DDS threads too, as ``taskset -a`` would) on ``cpu``
    (one CPU, or a set of them); threads started later inherit it from the thread that starts them."""
    cpus = {cpu} if isinstance(cpu, int) else set(cpu)
    tasks = [int(t) for t in os.listdir("/proc/self/task")] if os.path.isdir("/proc/self/task") else [0]
    for tid in tasks:
        try:
            os.sched_setaffinity(tid, cpus)
        except ProcessLookupError:  # a thread that ended meanwhile
            pass


def graph_cpus(mode: str, allowed: frozenset[int] | None = None) -> dict[str, int]:
    """The ``cpu`` parameter per node for ``mode`` (:data:`CPU_MODES`): under ``auto`` on two or more allowed
    CPUs, plant and controller on the first, recorder, road and player on the second; otherwise none."""
    if mode not in CPU_MODES:
        raise ValueError(f"must be one of {', '.join(CPU_MODES)} (got {mode!r})")
    cpus = sorted(allowed_cpus() if allowed is None else allowed)
    if mode == "off" or len(cpus) < 2:
        return {}
    return {node: cpus[group] for node, group in _GROUPS.items()}
