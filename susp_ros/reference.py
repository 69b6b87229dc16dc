"""``python -m susp_ros.reference``: alias of :mod:`susp_ros.apps.reference`."""

from susp_ros.apps.reference import main

if __name__ == "__main__":
    raise SystemExit(main())
