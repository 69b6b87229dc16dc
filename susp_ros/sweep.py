"""``python -m susp_ros.sweep``: alias of :mod:`susp_ros.apps.sweep`."""

from susp_ros.apps.sweep import main

if __name__ == "__main__":
    raise SystemExit(main())
