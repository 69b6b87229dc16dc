"""``python -m susp_ros.report``: alias of :mod:`susp_ros.apps.report`."""

from susp_ros.apps.report import main

if __name__ == "__main__":
    raise SystemExit(main())
