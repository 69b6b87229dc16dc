"""What a run of the graph is, for every layer (no ROS): its clock modes, its default domain, the
"no recorder" value of a bag argument and the run id every node of one run shares."""

from __future__ import annotations

import secrets

__all__ = ["DEFAULT_DOMAIN_ID", "EXTERNAL", "EXTERNAL_NODE_KEY", "MODES", "NO_BAG", "RUN_ID_KEY", "new_run_id"]

#: The plant's clock: ``lockstep`` (sim time, each period waits for its command and road sample,
#: deterministic) or ``realtime`` (a wall-clock timer at sim.control_rate that never waits).
MODES = ("lockstep", "realtime")

#: How a realtime plant waits for its next period (its node parameter ``clock``): ``timer`` (an
#: executor timer: it sleeps) or ``spin`` (its process's loop never sleeps; one CPU at 100 %).
CLOCKS = ("timer", "spin")

#: The controller choice that starts no controller node: the plant waits for the user's own node
#: publishing /suspension/orifice/command (docs/controller.md).
EXTERNAL = "external"

#: The bag label's key naming the node(s) that published the orifice commands of a run whose
#: controller reported no configuration (an external one).
EXTERNAL_NODE_KEY = "controller_node"

#: The ROS_DOMAIN_ID ``python -m susp_ros.run`` uses when none is set; the test and benchmark
#: domain leases never hand it out.
DEFAULT_DOMAIN_ID = 77

#: The bag argument that leaves the recorder out (``bag:=none``, ``--bag none``); a bag folder
#: of that name is written ``./none``.
NO_BAG = "none"

#: The key of the run id in every node's ``/suspension/config`` report (and in a bag's label).
RUN_ID_KEY = "run_id"


def new_run_id() -> str:
    """A run id: 12 random hexadecimal digits, the same for every node of one run."""
    return secrets.token_hex(6)
