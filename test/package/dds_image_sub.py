"""Test helper process: receive one sensor_msgs/Image and report it.

Usage: ``python dds_image_sub.py TOPIC MAX_SECONDS``. Subscribes with reliable QoS and on
the first message prints one JSON line (sha256 of the data bytes, size fields, encoding,
frame_id, stamp) and exits 0; exits 1 if nothing arrives within MAX_SECONDS.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image


def main() -> int:
    topic, max_seconds = sys.argv[1], float(sys.argv[2])
    received: list[Image] = []
    rclpy.init()
    try:
        node = rclpy.create_node('test_image_sub')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(Image, topic, received.append, qos)
        deadline = time.monotonic() + max_seconds
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not received:
            print(f'subscriber: nothing on {topic} in {max_seconds} s', file=sys.stderr)
            return 1
        msg = received[0]
        data = bytes(msg.data)
        report = {
            'sha256': hashlib.sha256(data).hexdigest(),
            'bytes': len(data),
            'height': msg.height,
            'width': msg.width,
            'step': msg.step,
            'encoding': msg.encoding,
            'frame_id': msg.header.frame_id,
            'stamp_ns': msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
        }
        print(json.dumps(report), flush=True)
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
