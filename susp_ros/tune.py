"""``python -m susp_ros.tune``: alias of :mod:`susp_ros.apps.tune`."""

from susp_ros.apps.tune import main

if __name__ == "__main__":
    raise SystemExit(main())
