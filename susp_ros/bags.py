"""``python -m susp_ros.bags``: alias of :mod:`susp_ros.apps.bags`."""

from susp_ros.apps.bags import main

if __name__ == "__main__":
    raise SystemExit(main())
