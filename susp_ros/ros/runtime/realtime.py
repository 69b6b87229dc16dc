"""Real-time practice for the nodes of the control path, as far as the machine permits it.

What the ROS 2 real-time working group recommends for a control loop on Linux: a real-time
scheduling policy (``SCHED_FIFO``) for its threads, memory locked (``mlockall``: no page of the
process is paged out under it), and a CPU of its own (:mod:`susp_ros.ros.runtime.cpus`). Each is
asked for, never required: a node that does not get one (no ``CAP_SYS_NICE`` or ``RLIMIT_RTPRIO``,
no ``CAP_IPC_LOCK`` or ``RLIMIT_MEMLOCK``, an OS without them) runs on without it, and says in one
start-up line what it got (:func:`RealtimeSetup.line`).

A thread that spins (the plant's loop on its spin clock) stays under the normal scheduler, at
the highest weight it may have (nice -20): a ``SCHED_FIFO`` thread that never sleeps would hold
its CPU from every other thread until the kernel's guard for them (real-time throttling, the
fair server: 50 ms of each second) stops it for a stretch of ticks. The other threads of that
process (DDS's receive threads) get the priority: what arrives is taken into the reader at once,
even while the loop spins on the same CPU, and a ``SCHED_FIFO`` controller pinned beside the
plant preempts the spinning loop the moment a state reaches it. No rclpy here.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import subprocess
import sys
import threading
from dataclasses import dataclass, field

__all__ = ["MAX_PRIORITY", "SPIN_NICE", "CpuKeeper", "RealtimeSetup", "lock_memory", "process_threads", "raise_weight",
           "set_fifo"]

#: The highest ``rt_priority`` a node takes (``sched_get_priority_max(SCHED_FIFO)`` on Linux is 99;
#: the kernel's own threads that must preempt everything run above 90).
MAX_PRIORITY = 90

#: The nice value a spinning thread asks for: the largest share of its CPU the normal scheduler gives.
SPIN_NICE = -20

_MCL_CURRENT, _MCL_FUTURE, _MCL_ONFAULT = 1, 2, 4


def process_threads() -> list[int]:
    """The thread ids of this process (empty where the OS does not list them)."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []


def set_fifo(priority: int, skip: frozenset[int] = frozenset()) -> str | None:
    """``SCHED_FIFO`` at ``priority`` for every thread of this process but ``skip`` (thread ids);
    None when it was granted, else why not (one short phrase)."""
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None or not hasattr(os, "SCHED_FIFO"):
        return "this OS has no SCHED_FIFO"
    tids = [t for t in process_threads() if t not in skip]
    if not tids:
        return "this OS does not list the process's threads"
    for tid in tids:
        try:
            setter(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
        except PermissionError:
            return "not permitted (needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least the priority)"
        except OSError as exc:
            return exc.strerror or str(exc)
    return None


def raise_weight(nice: int = SPIN_NICE) -> str | None:
    """The calling thread at ``nice`` (Linux: a thread's own nice value); None when granted, else why not."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
    except PermissionError:
        return "not permitted (needs CAP_SYS_NICE or an RLIMIT_NICE that allows it)"
    except (OSError, AttributeError) as exc:
        return getattr(exc, "strerror", None) or str(exc)
    return None


def lock_memory() -> str | None:
    """``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)``: every page the process has touched or will
    touch stays in memory (on fault: the threads' stacks are not made resident up front). None when
    granted, else why not."""
    name = ctypes.util.find_library("c")
    if name is None:
        return "no C library to ask"
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        mlockall = libc.mlockall
    except (OSError, AttributeError):
        return "this OS has no mlockall"
    if mlockall(_MCL_CURRENT | _MCL_FUTURE | _MCL_ONFAULT) == 0:
        return None
    errno = ctypes.get_errno()
    return "not permitted (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK)" if errno in (1, 12) else os.strerror(errno)


@dataclass
class RealtimeSetup:
    """What a node of the control path asked for and got: ``priority`` (0: the normal scheduler) for
    its threads, ``spinning``: the calling thread spins (it keeps the normal scheduler), memory locked.

    :meth:`apply` asks; it may be called again once the process has made more threads (the DDS
    threads of a graph that matched later): the threads it finds then get the priority too."""

    priority: int
    lock: bool = True
    spinning: bool = False
    fifo_error: str | None = None
    lock_error: str | None = None
    nice_error: str | None = None
    applied: bool = False
    skipped: frozenset[int] = field(default_factory=frozenset)
    keeper: CpuKeeper | None = None  # set by whoever keeps the node's CPU awake (stopped at the end of the run)

    def apply(self) -> None:
        if self.lock and not self.applied:
            self.lock_error = lock_memory()
        if self.priority > 0 and self.fifo_error is None:
            self.skipped = frozenset({threading.get_native_id()}) if self.spinning else frozenset()
            self.fifo_error = set_fifo(self.priority, self.skipped)
            if self.spinning and not self.applied:
                self.nice_error = raise_weight()
        self.applied = True

    def line(self, cpu: str) -> str:
        """One line: what the node got of SCHED_FIFO, mlockall and its CPU (``cpu``: how it was placed)."""
        if self.priority <= 0:
            fifo = "SCHED_FIFO not asked for (rt_priority 0)"
        elif self.fifo_error:
            fifo = f"SCHED_FIFO {self.priority}: {self.fifo_error}"
        else:
            fifo = f"SCHED_FIFO {self.priority} for " + ("its DDS threads" if self.spinning else "every thread")
            if self.spinning:
                fifo += (f", its spinning loop normal scheduler ({self.nice_error})" if self.nice_error else
                         f", its spinning loop normal scheduler at nice {SPIN_NICE}")
        if not self.lock:
            memory = "memory not locked"
        else:
            memory = f"mlockall: {self.lock_error}" if self.lock_error else "memory locked (mlockall)"
        return f"real time: {fifo}; {memory}; {cpu}"


#: The SCHED_IDLE process of a :class:`CpuKeeper`: a loop that only keeps its CPU from sleeping.
_KEEPER = "while True: pass"


def _keeper_setup(cpu: int) -> None:  # (runs in the child, before it execs)
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    name = ctypes.util.find_library("c")
    if name is not None:  # PR_SET_PDEATHSIG = 1: it ends with the process that made it, however that ends
        ctypes.CDLL(name).prctl(1, 9)


class CpuKeeper:
    """Keep ``cpu`` from going to sleep while a realtime run lasts: a process on it at the lowest
    priority there is (``SCHED_IDLE``), which runs only when nothing else wants the CPU and gives it
    up the moment anything does. On a virtual machine a CPU that went to sleep can come back
    milliseconds late; one that never sleeps wakes a sleeping timer or a message's reader at once.
    The cost is that CPU at 100 %, taken from no one. Any user may start one (lowering a priority
    needs no right); :meth:`start` returns why not, or None."""

    def __init__(self, cpu: int) -> None:
        self.cpu = cpu
        self.proc: subprocess.Popen | None = None

    def start(self) -> str | None:
        if not hasattr(os, "SCHED_IDLE") or not hasattr(os, "sched_setaffinity"):
            return "this OS has no SCHED_IDLE"
        try:
            self.proc = subprocess.Popen([sys.executable, "-S", "-c", _KEEPER], stdin=subprocess.DEVNULL,
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                         preexec_fn=lambda: _keeper_setup(self.cpu))  # noqa: PLW1509
        except (OSError, subprocess.SubprocessError) as exc:
            return getattr(exc, "strerror", None) or str(exc)
        return None

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None
