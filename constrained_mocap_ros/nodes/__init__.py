"""ROS 2 nodes (rclpy): the only subpackage of constrained_mocap_ros that imports rclpy.

One module per executable, ``nodes/<name>.py`` with ``main(args=None) -> None``,
registered by adding ``<name>`` to ``NODE_EXECUTABLES`` in setup.py; colcon then
installs it as ``lib/constrained_mocap_ros/<name>`` (``ros2 run constrained_mocap_ros
<name>``) and ``pip install -e .`` as a command in the venv. This ``__init__`` itself
imports nothing, so ``import constrained_mocap_ros.nodes`` works without rclpy.
"""

from __future__ import annotations

__all__: list[str] = []
