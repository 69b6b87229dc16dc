"""``python -m susp_ros.sim``: alias of :mod:`susp_ros.apps.sim`."""

from susp_ros.apps.sim import main

if __name__ == "__main__":
    raise SystemExit(main())
