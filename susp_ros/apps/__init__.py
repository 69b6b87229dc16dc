"""The programs: every ``python -m susp_ros.X`` and what the console scripts run.

Each parses its command line, checks the request (one ``error:`` line, exit status 2, nothing
written), calls the library and prints. Nothing in the package imports this subpackage; the
modules ``susp_ros.<program>`` (``sim``, ``run``, ``job``, ``compare``, ``report``, ``sweep``,
``bound``, ``bags``, ``tune``, ``calibrate``, ``reference``, ``params_table``) are two-line aliases that keep the
documented ``python -m susp_ros.<program>`` working. :mod:`~susp_ros.apps.cli` and
:mod:`~susp_ros.apps.config_edit` are the programs' own plumbing.
"""
