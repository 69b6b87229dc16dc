"""``python -m susp_ros.job``: alias of :mod:`susp_ros.apps.job`."""

from susp_ros.apps.job import main

if __name__ == "__main__":
    raise SystemExit(main())
