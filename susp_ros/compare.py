"""``python -m susp_ros.compare``: alias of :mod:`susp_ros.apps.compare`."""

from susp_ros.apps.compare import main

if __name__ == "__main__":
    raise SystemExit(main())
