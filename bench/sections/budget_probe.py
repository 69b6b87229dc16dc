"""Run a node module with its per-period work timed: where a period's CPU time goes.

    python bench/sections/budget_probe.py OUT_DIR [--samples KEY,...] -m susp_ros.ros.nodes.plant --ros-args ...

Starts ``python -m MODULE ARGS`` in this process after wrapping, by their public names, what a
period calls: rclpy's ``Publisher.publish`` (per topic), every subscription callback of the graph's
(:func:`susp_ros.ros.runtime.topics.subscription`, per topic: the controller's answer, the
recorder's write, the plant's take of a command), the period stepper's ``advance`` (the plant's
step), each part's CPU time (its thread's) without the timed parts it calls. At exit it writes
``OUT_DIR/<node>.json``: per timed part its count and total seconds, and the process's CPU seconds
(every thread) and wall seconds from its first to its last call of a part of a period. The
benchmark divides by the periods of the run: what is left of the CPU time once the timed parts are
taken off is the executor's and DDS's (the wait sets, the wake-ups, the receive threads).

``--samples KEY,...``: the timed parts of which every call is kept too, under ``samples`` in the
JSON: per call its thread CPU time and wall time [s], each with the timed parts it calls (the whole
call). The key ``preview_lqr command`` times the law's command itself
(``PreviewLqrController.command``, which the controller's answer to a state calls).
"""

from __future__ import annotations

import atexit
import functools
import json
import os
import runpy
import sys
import time
from pathlib import Path


def _IN_RUN(key: str) -> bool:  # noqa: N802 - a predicate used like a constant
    """A part of the run's periods (what the window of CPU time is measured over): a data topic's."""
    return "joint_states" in key or "orifice/command" in key or "/clock" in key or key == "plant step"


def main() -> None:
    out_dir = Path(sys.argv[1])
    rest = sys.argv[2:]
    sampled: set[str] = set()
    if rest[:1] == ["--samples"] and len(rest) > 1:
        sampled, rest = set(rest[1].split(",")), rest[2:]
    if rest[:1] != ["-m"] or len(rest) < 2:
        raise SystemExit("usage: budget_probe.py OUT_DIR [--samples KEY,...] -m MODULE [ARGS...]")
    module = rest[1]
    sys.argv = [module, *rest[2:]]
    parts: dict[str, list[float]] = {}
    samples: dict[str, list[tuple[float, float]]] = {key: [] for key in sampled}

    inner = [0.0]  # time of the timed parts inside the one running now: each part counts its own time only
    window = {"cpu0": None, "wall0": None, "cpu1": 0.0, "wall1": 0.0}  # first and last timed call of the run

    def clocked(key: str, func, *args, **kwargs):
        entry = parts.setdefault(key, [0, 0.0])
        outer, inner[0] = inner[0], 0.0
        if window["cpu0"] is None and _IN_RUN(key):
            window["cpu0"], window["wall0"] = time.process_time(), time.perf_counter()
        w0 = time.perf_counter()
        t0 = time.thread_time()
        try:
            return func(*args, **kwargs)
        finally:
            spent = time.thread_time() - t0
            if window["cpu0"] is not None:  # (only what runs within the run's window counts)
                entry[0] += 1
                entry[1] += spent - inner[0]
                if key in samples:
                    samples[key].append((spent, time.perf_counter() - w0))
            inner[0] = outer + spent
            if window["cpu0"] is not None and _IN_RUN(key):
                window["cpu1"], window["wall1"] = time.process_time(), time.perf_counter()

    def timed(key: str, func):
        @functools.wraps(func)
        def wrapper(*args, **kwargs):
            return clocked(key, func, *args, **kwargs)

        return wrapper

    from rclpy.publisher import Publisher

    from susp_ros.engine import stepper
    from susp_ros.ros.runtime import topics

    publish = Publisher.publish

    def timed_publish(self, msg):
        return clocked(f"publish {self.topic_name}", publish, self, msg)

    Publisher.publish = timed_publish
    stepper.PeriodStepper.advance = timed("plant step", stepper.PeriodStepper.advance)
    subscription = topics.subscription

    def timed_subscription(node, topic, callback, **kwargs):
        return subscription(node, topic, timed(f"{node.get_name()} takes {topic.name}", callback), **kwargs)

    topics.subscription = timed_subscription
    if "preview_lqr command" in sampled:
        from susp_ros.control.preview import PreviewLqrController

        PreviewLqrController.command = timed("preview_lqr command", PreviewLqrController.command)
    if "preview_mpc command" in sampled:
        from susp_ros.control.preview_mpc import PreviewMpcController

        PreviewMpcController.command = timed("preview_mpc command", PreviewMpcController.command)
    for name in ("plant", "controller", "road", "recorder"):  # the nodes import it by name
        mod = sys.modules.get(f"susp_ros.ros.nodes.{name}")
        if mod is not None:
            mod.subscription = timed_subscription
    from susp_ros.ros.runtime import node

    node.subscription = timed_subscription  # (the configuration reports' subscription of every node)
    started = time.perf_counter()

    def write() -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        name = module.rsplit(".", 1)[-1]
        cpu0 = window["cpu0"] if window["cpu0"] is not None else 0.0
        wall0 = window["wall0"] if window["wall0"] is not None else 0.0
        data = {"parts": {k: {"n": n, "s": s} for k, (n, s) in parts.items()},
                "cpu_s": max(0.0, window["cpu1"] - cpu0), "wall_s": max(0.0, window["wall1"] - wall0),
                "process_wall_s": time.perf_counter() - started, "pid": os.getpid(),
                "samples": {k: {"cpu_s": [c for c, _ in v], "wall_s": [w for _, w in v]} for k, v in samples.items()}}
        (out_dir / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")

    atexit.register(write)
    import importlib

    for name in ("plant", "controller", "road", "recorder"):  # patched before the module runs them
        mod = importlib.import_module(f"susp_ros.ros.nodes.{name}")
        mod.subscription = timed_subscription
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
