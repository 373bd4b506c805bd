"""Publishes sensor_msgs/JointState on /faults/joints at RATE Hz: ``joint_publisher.py RATE [PAD]``.

Message i has position [i] (then PAD zeros, default none: a bigger message fills transport buffers
sooner) and header stamp = the wall time it was published, so a recording's last message tells
when it was sent. Runs until SIGINT/SIGTERM.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState


def main() -> None:
    rate = float(sys.argv[1])
    pad = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    rclpy.init()
    node = rclpy.create_node('faults_joint_publisher')
    pub = node.create_publisher(JointState, '/faults/joints', 100)
    i = 0
    try:
        while rclpy.ok():
            msg = JointState(name=['j'], position=[float(i)] + [0.0] * pad)
            now = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
            pub.publish(msg)
            i += 1
            time.sleep(1.0 / rate)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == '__main__':
    main()
