"""tracker parameters over the ROS parameter services: descriptors, ranges, validation on change."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters

from constrained_mocap_ros.bag import BagWriter
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model.loader import load_model
from node_procs import stop_node


def call(executor, client, request, timeout=20.0):
    assert client.wait_for_service(timeout_sec=timeout), client.srv_name
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=timeout)
    assert future.done(), client.srv_name
    return future.result()


def test_parameters_are_described_ranged_and_validated(tmp_path: Path, ros_env: dict[str, str]):
    bag = tmp_path / 'desc'
    with BagWriter(bag) as writer:
        writer.write_description(1, model_yaml=load_model('cyclist').yaml_text, rig_yaml=load_rig('lab4').scaled_to(80, 60).to_yaml())
    tracker = subprocess.Popen(
        [sys.executable, '-m', 'constrained_mocap_ros.nodes.tracker', '--ros-args', '-p', f'description_bag:={bag}'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('param_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        describe = node.create_client(DescribeParameters, '/tracker/describe_parameters')
        setp = node.create_client(SetParameters, '/tracker/set_parameters')
        getp = node.create_client(GetParameters, '/tracker/get_parameters')
        deadline = time.monotonic() + 30
        while not describe.wait_for_service(timeout_sec=0.2):
            assert tracker.poll() is None, tracker.communicate()[0]
            assert time.monotonic() < deadline, 'tracker parameter services never appeared'
        got = call(executor, describe, DescribeParameters.Request(names=['slop', 'queue_size', 'iterations', 'mode']))
        desc = {d.name: d for d in got.descriptors}
        assert desc['slop'].floating_point_range[0].to_value == 10.0
        assert desc['queue_size'].integer_range[0].from_value == 1
        assert 'iterations' in desc['iterations'].description
        assert 'replay' in desc['mode'].additional_constraints

        def set_param(name, value):
            if isinstance(value, str):
                pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
            else:
                pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
            return call(executor, setp, SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)])).results[0]

        bad = set_param('iterations', 0)
        assert not bad.successful and 'iterations' in bad.reason
        startup_only = set_param('mode', 'live')
        assert not startup_only.successful and 'start-up' in startup_only.reason
        good = set_param('iterations', 4)
        assert good.successful, good.reason
        values = call(executor, getp, GetParameters.Request(names=['iterations'])).values
        assert values[0].integer_value == 4
        node.destroy_node()
    finally:
        try:
            rclpy.shutdown(context=context)
        finally:
            log = stop_node(tracker, timeout=20)
    assert tracker.returncode == 0, log
    assert 'rebuilding the core' in log
