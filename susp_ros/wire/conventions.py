"""What a run of the graph is, for every layer (no ROS): its clock modes, its default domain, the
"no recorder" value of a bag argument and the run id every node of one run shares."""

from __future__ import annotations

import secrets

__all__ = ["DEFAULT_DOMAIN_ID", "EXTERNAL", "EXTERNAL_NODE_KEY", "FOREIGN_KEY", "FOREIGN_PUBLISHER", "MODES", "NO_BAG",
           "RUN_ID_KEY", "new_run_id"]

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

#: The bag label's key (and the key of the plant's "run complete" on /diagnostics) naming the nodes
#: that published on /suspension/orifice/command besides the run's controller: foreign publishers,
#: whose commands the plant did not apply (docs/controller.md). ``report`` refuses such a bag unless
#: told (``--allow-foreign``).
FOREIGN_KEY = "foreign_publishers"

#: The key of the plant's /diagnostics status that names one foreign publisher when it is first seen.
FOREIGN_PUBLISHER = "foreign_publisher"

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

#: The Foxglove bridge's WebSocket port (on 127.0.0.1 only): its node parameter ``port`` and ``run --foxglove``.
DEFAULT_FOXGLOVE_PORT = 8765


def foxglove_port(value: str | int | None) -> int | None:
    """The Foxglove bridge's port from a launch argument or option: ``false``/empty = none,
    ``true`` = :data:`DEFAULT_FOXGLOVE_PORT`, else a port 1-65535 (InputError naming ``foxglove`` otherwise)."""
    from susp_ros.errors import InputError

    text = str(value).strip().lower() if value is not None else ""
    if text in ("", "false", "none", "off"):
        return None
    if text == "true":
        return DEFAULT_FOXGLOVE_PORT
    if not text.isdigit() or not 1 <= int(text) <= 65535:
        raise InputError(f"foxglove: must be false, true or a port 1-65535 (got {value!r})")
    return int(text)
