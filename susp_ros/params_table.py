"""``python -m susp_ros.params_table``: alias of :mod:`susp_ros.apps.params_table`."""

from susp_ros.apps.params_table import main

if __name__ == "__main__":
    raise SystemExit(main())
