"""``python -m susp_ros.bag info|export``: the bag tools, as the issue of the ``ros2 bag`` user names
them; the same program as ``python -m susp_ros.bags`` (:mod:`susp_ros.apps.bags`). Like the aliases
``susp_ros/<program>.py``, nothing imports this module (pyproject.toml lets it alone import a program
from inside the library)."""

from susp_ros.apps.bags import main

if __name__ == "__main__":
    raise SystemExit(main(prog="python -m susp_ros.bag"))
