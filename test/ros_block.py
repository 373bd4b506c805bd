"""Source text that makes a fresh interpreter refuse every ROS 2 module (for ``python -c`` probes).

``BLOCK_ROS`` collects the top-level modules of every installed ``ros-*`` distribution (rclpy,
sensor_msgs, rosidl_*, ament_*, ...) into ``blocked`` and puts a meta-path finder first that
raises ImportError for them; ``blocker_works`` says whether ``import rclpy`` then fails. Prepend it
to the probe's own code.
"""

from __future__ import annotations

BLOCK_ROS = r'''
import importlib
import importlib.abc
import importlib.metadata
import sys

blocked = set()
for dist in importlib.metadata.distributions():
    if not (dist.metadata['Name'] or '').lower().startswith('ros-'):
        continue
    top_level = dist.read_text('top_level.txt') or ''
    blocked.update(top_level.split())
blocked.discard('ros_wheels_bootstrapper')  # already ran from its .pth at start-up


class BlockRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition('.')[0] in blocked:
            raise ImportError(f'{name} is blocked: the core must not import ROS 2 modules')
        return None


sys.meta_path.insert(0, BlockRos())
try:
    import rclpy  # noqa: F401
    blocker_works = False
except ImportError:
    blocker_works = True
'''
