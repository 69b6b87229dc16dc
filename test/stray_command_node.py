"""A stray node on a run's domain: it publishes orifice commands that are out of range but finite
(1 m^2 each side, the plant clamps such a command to its maximum area) on the run's command topic,
each one an answer to the plant's latest state: the state's header (stamp, frame id) copied, so it
is stamped with the plant's current time, as a second controller's would be. Plain rclpy.

    python test/stray_command_node.py NAME FROM_SECONDS

NAME: its node name. FROM_SECONDS: its publisher is made (it joins the command topic) once it has
heard a state stamped at or after that sim time; 0: it is on the topic from its start, and until
the first state it also sends one command stamped t=0 every 10 ms (a stray that speaks during the
run's start-up). It prints ``joined`` when its publisher exists, and leaves by itself once the
plant has left the graph.
"""

import sys

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

STATE, COMMAND = "/suspension/joint_states", "/suspension/orifice/command"
NAMES = ["left_orifice", "right_orifice"]


class StrayNode(Node):
    def __init__(self, name: str, from_ns: int) -> None:
        super().__init__(name)
        self.qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.from_ns, self.pub, self.heard, self.sent = from_ns, None, False, 0
        if from_ns <= 0:
            self._join()
            self.early = self.create_timer(0.01, self._early)
        self.create_subscription(JointState, STATE, self.on_state, self.qos)
        self.create_timer(1.0, self.check_plant)

    def _join(self) -> None:
        self.pub = self.create_publisher(JointState, COMMAND, self.qos)
        print("joined", flush=True)

    def _send(self, header: Header) -> None:
        self.pub.publish(JointState(header=header, name=NAMES, position=[1.0, 1.0], velocity=[0.0, 0.0],
                                    effort=[0.0, 0.0]))
        self.sent += 1

    def _early(self) -> None:
        if self.heard:
            self.early.cancel()
            return
        self._send(Header())  # stamp 0: an answer to x_0 before the plant has sent it

    def on_state(self, msg: JointState) -> None:
        self.heard = True
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.pub is None and ns >= self.from_ns:
            self._join()
        if self.pub is not None:
            self._send(msg.header)

    def check_plant(self) -> None:
        if self.heard and self.count_publishers(STATE) == 0:
            print(f"the plant has left: {self.sent} commands sent", flush=True)
            raise SystemExit(0)


def main() -> int:
    rclpy.init()
    try:
        rclpy.spin(StrayNode(sys.argv[1], round(float(sys.argv[2]) * 1e9)))
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
