"""``nodes.common.run_node``, the main() of every node: how a stop ends it."""
from __future__ import annotations

import pytest
import rclpy
from rclpy.node import Node

from constrained_mocap_ros.nodes import common


class _Spinner:
    """An executor whose spin meets the context shut down under it, as a SIGINT between the
    loop's ``rclpy.ok()`` and ``spin_once`` does (rclpy's wait then cannot make its timer)."""

    def __init__(self, shut_down: bool) -> None:
        self.shut_down = shut_down

    def add_node(self, node: Node) -> None:
        pass

    def spin_once(self, timeout_sec: float | None = None) -> None:
        if self.shut_down:
            rclpy.shutdown()  # what the default SIGINT handler does
        raise common.RCLError('failed to create timer: the given context is not valid')


def _stopping_node(closed: list):
    class Stopping(Node):
        def __init__(self) -> None:
            super().__init__('run_node_test')

        def close(self) -> None:
            closed.append(True)

    return Stopping


def test_a_stop_that_shuts_the_context_down_during_a_spin_is_a_clean_exit(monkeypatch):
    closed: list = []
    monkeypatch.setattr(common, 'make_executor', lambda kind, threads: _Spinner(shut_down=True))
    assert common.run_node(_stopping_node(closed), ['--ros-args']) == 0
    assert closed == [True] and not rclpy.ok()


def test_an_rcl_error_while_the_context_is_up_is_not_taken_for_a_stop(monkeypatch):
    closed: list = []
    monkeypatch.setattr(common, 'make_executor', lambda kind, threads: _Spinner(shut_down=False))
    with pytest.raises(common.RCLError, match='context is not valid'):
        common.run_node(_stopping_node(closed), ['--ros-args'])
    assert closed == [True] and not rclpy.ok()  # closed and shut down all the same
