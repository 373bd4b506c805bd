"""Test helper process: publish one known sensor_msgs/Image over and over.

Usage: ``python dds_image_pub.py TOPIC SEED MAX_SECONDS``. Publishes a 64x48 rgb8 image
filled from ``np.random.default_rng(SEED)`` every 20 ms with reliable QoS until it is
terminated or MAX_SECONDS pass (then exits 1). Prints ``ready`` once its publisher exists.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

WIDTH, HEIGHT = 64, 48


def make_pixels(seed: int) -> np.ndarray:
    """Return the test pattern, shape (HEIGHT, WIDTH, 3), uint8."""
    return np.random.default_rng(seed).integers(0, 256, size=(HEIGHT, WIDTH, 3), dtype=np.uint8)


def main() -> int:
    topic, seed, max_seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    pixels = make_pixels(seed)
    rclpy.init()
    try:
        node = rclpy.create_node('test_image_pub')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        publisher = node.create_publisher(Image, topic, qos)
        msg = Image()
        msg.header.frame_id = 'cam0_optical'
        msg.header.stamp.sec = 1
        msg.header.stamp.nanosec = 2
        msg.height, msg.width = HEIGHT, WIDTH
        msg.encoding = 'rgb8'
        msg.is_bigendian = 0
        msg.step = WIDTH * 3
        msg.data = pixels.tobytes()
        print('ready', flush=True)
        deadline = time.monotonic() + max_seconds
        while time.monotonic() < deadline:
            publisher.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.02)
        print('publisher: time is up', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
