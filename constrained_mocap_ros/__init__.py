"""constrained_mocap_ros: markerless multi-camera motion capture of athletes with sports gear.

A kinematic-chain tracker with soft geometric constraints between the athlete and the
gear (cyclist on a bike, snowboarder on a board), after Rosenhahn et al., with ROS 2
Jazzy nodes around it. Everything except :mod:`constrained_mocap_ros.nodes` is plain
Python (numpy, scipy, OpenCV, rosbags) and imports without rclpy.
"""

from __future__ import annotations

from constrained_mocap_ros.errors import MocapError

__all__ = ['MocapError', '__version__']

# Single source of the version: setup.py reads this line, package.xml must match it.
__version__ = '0.1.0'
