"""The composed graph: plant, controller, road and recorder as nodes of one process and one executor.

    ros2 run susp_ros graph [--nodes recorder,road,controller,plant] --ros-args \\
        --params-file config/params.yaml [--params-file my_nodes.yaml] [-p plant:mode:=realtime] ...

Each node is the one its own executable runs (same name, topics, services and parameters); only
the process is shared, so a period's hand-offs (plant -> controller -> plant, road, /clock, the
recorder) cost no wake-up of another process. ``--nodes`` names the nodes of the process (any of
recorder, road, controller, plant; default road,controller,plant); they are made in that order
of :data:`susp_ros.ros.spec.NODE_ORDER` whatever the order given. The parameter rules
(:func:`susp_ros.ros.runtime.node_main.run_nodes`): ``-p name:=value`` goes to every node that has the
parameter, ``-p node:name:=value`` to that node only, and a params file's ``node:`` section to
that node; a ``-p`` no node takes, or a section or prefix naming no node of the process, is one
line and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial

from rclpy.utilities import remove_ros_args

from susp_ros.ros.runtime.node_main import run_nodes
from susp_ros.ros.spec import COMPOSABLE, NODE_ORDER

DEFAULT_NODES = ("road", "controller", "plant")


def _factory(name: str, names: list[str]):
    """The node class of ``name`` (imported only for the nodes the process runs); the recorder of
    a process with the plant takes its messages in batches (``RecorderNode(batched=True)``)."""
    if name == "plant":
        from susp_ros.ros.nodes.plant import PlantNode

        return PlantNode
    if name == "controller":
        from susp_ros.ros.nodes.controller import ControllerNode

        return ControllerNode
    if name == "road":
        from susp_ros.ros.nodes.road import RoadNode

        return RoadNode
    from susp_ros.ros.nodes.recorder import RecorderNode

    return partial(RecorderNode, batched="plant" in names)


def parse_nodes(text: str) -> list[str]:
    """The nodes a ``--nodes`` value names, in start order; ValueError naming a wrong one."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    wrong = [n for n in names if n not in COMPOSABLE]
    if wrong or not names:
        raise ValueError(f"--nodes: {', '.join(wrong) or 'none given'}: must be some of {', '.join(COMPOSABLE)}")
    if len(set(names)) != len(names):
        raise ValueError(f"--nodes: a node named twice ({text})")
    return [n for n in NODE_ORDER if n in names]


class _Arguments(argparse.ArgumentParser):
    """argparse, with a bad command line as one ``error:`` line and exit status 2 (as the nodes refuse)."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        print(f"error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def main(args: list[str] | None = None) -> int:
    args = list(args if args is not None else sys.argv)
    ap = _Arguments(prog="graph", description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", default=",".join(DEFAULT_NODES),
                    help=f"the nodes of this process, some of {', '.join(COMPOSABLE)} (default: %(default)s)")
    own = ap.parse_args(remove_ros_args(args)[1:])
    try:
        names = parse_nodes(own.nodes)
    except ValueError as exc:
        ap.error(str(exc))
    return run_nodes({name: _factory(name, names) for name in names}, args)


if __name__ == "__main__":
    raise SystemExit(main())
