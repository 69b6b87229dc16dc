"""``python -m susp_ros.calibrate``: alias of :mod:`susp_ros.apps.calibrate`."""

from susp_ros.apps.calibrate import main

if __name__ == "__main__":
    raise SystemExit(main())
