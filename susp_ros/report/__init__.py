"""Tables and plots from recorded bags: ``python -m susp_ros.report BAG... [--out DIR]``.

Each bag's metadata.yaml names its scenario, controller and control rate (custom_data, written by
``python -m susp_ros.run`` from what the nodes reported they ran); the metrics are computed from
the recorded time series at the recorded rate, exactly as the offline engine computes them from
its own. ``--config`` gives the model the runs used (tire stiffness, static load, stroke limit,
the road's impacts).

``python -m susp_ros.report --recover BAG`` repairs a bag whose recorder was killed
(SIGKILL): each truncated MCAP file is rewritten from its complete chunks into a complete
file (summary, footer) that rosbags, mcap's SeekingReader and ``ros2 bag`` open, the
damaged original is kept beside it as ``<file>.orig``, and metadata.yaml is written for the
repaired files. One line per bag tells the messages recovered and the bytes dropped from the
tail; an intact bag is left alone (see :mod:`susp_ros.bag.recover`).

``python -m susp_ros.report --animate BAG [--out FILE.gif] [--fps N]`` draws the half-vehicle over
the run of one bag, from the bag alone (:mod:`~susp_ros.report.animate`).

The modules: :mod:`~susp_ros.report.command` (the command line), :mod:`~susp_ros.report.runs`
(a bag -> its label, columns, control period and metrics), :mod:`~susp_ros.report.recovery`
(the ``--recover`` mode) and :mod:`~susp_ros.report.animate` (the ``--animate`` mode).
"""
