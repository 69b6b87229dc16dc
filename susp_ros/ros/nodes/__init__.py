"""The nodes: plant, controller, road, recorder, player and the composed graph. Each is messages in,
a library call, messages out, on :mod:`susp_ros.ros.runtime`."""
