"""Logs the receive time of every /faults/joints message: ``joint_witness.py LOG``.

A second subscriber beside the recorder, with the recorder's QoS (reliable, keep last 100): one
line ``receive_ns index`` per message, written unbuffered. When the recorder and the witness see
the same late arrival, delivery (publisher or DDS) held it back, not the recorder.
"""
from __future__ import annotations

import os
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState


def main() -> None:
    fd = os.open(sys.argv[1], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    rclpy.init()
    node = rclpy.create_node('faults_joint_witness')

    def on_joints(msg: JointState) -> None:
        os.write(fd, f'{time.time_ns()} {int(msg.position[0])}\n'.encode())

    qos = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, '/faults/joints', on_joints, qos)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        os.close(fd)


if __name__ == '__main__':
    main()
