"""The graph's interface without ROS: what goes over the wire, readable by every layer.

:mod:`~susp_ros.wire.topics` is the topic table (names, types, latching, joint names,
frames); :mod:`~susp_ros.wire.decode` turns messages into plain values. Both the nodes
(:mod:`susp_ros.ros`) and the bag readers (:mod:`susp_ros.bag`) use them; this package
imports neither, nor rclpy or a message package.
"""
