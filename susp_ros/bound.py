"""``python -m susp_ros.bound``: alias of :mod:`susp_ros.apps.bound`."""

from susp_ros.apps.bound import main

if __name__ == "__main__":
    raise SystemExit(main())
