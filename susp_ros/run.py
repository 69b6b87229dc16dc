"""``python -m susp_ros.run``: alias of :mod:`susp_ros.apps.run`."""

from susp_ros.apps.run import main

if __name__ == "__main__":
    raise SystemExit(main())
