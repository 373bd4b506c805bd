"""Shared rclpy helpers of the nodes: node main skeleton, parameters, message classes, QoS, time.

The main skeleton follows ros2/examples' minimal nodes: ``rclpy.init`` and
``shutdown`` in ``try``/``finally``; ``KeyboardInterrupt`` and
``ExternalShutdownException`` (rclpy's SIGINT/SIGTERM handlers shut the context down)
end the spin quietly, then the node's ``close()`` runs, so recorders flush.
"""

from __future__ import annotations

import importlib
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.msgconv import ns_to_sec_nsec, sec_nsec_to_ns
from constrained_mocap_ros.pipeline.parameters import ParameterSpec, parameter_specs

#: The error rclpy's C layer raises (e.g. a wait on a context already shut down).
RCLError = _rclpy.RCLError

__all__ = [
    'NodeError',
    'closing_logger',
    'declare_config',
    'declare_parameters',
    'finish_on_stop',
    'parameter_descriptor',
    'message_class',
    'ns_to_time',
    'qos_from_dict',
    'qos_from_rosbags',
    'qos_to_rosbags',
    'run_node',
    'time_to_ns',
]


class NodeError(MocapError):
    """A node cannot start: bad parameter, unreadable file or unknown type."""


def message_class(msgtype: str) -> type:
    """Return the rclpy message class of ``'pkg/msg/Name'`` (or ``'pkg/Name'``).

    Raises:
        NodeError: The package or the type cannot be imported.
    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3:
        msg = f'message type {msgtype!r} is not of the form pkg/msg/Name'
        raise NodeError(msg)
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError) as err:
        msg = f'message type {msgtype!r} cannot be imported here: {err}'
        raise NodeError(msg) from err


_ARRAY_TYPES = {
    'bool_array': Parameter.Type.BOOL_ARRAY,
    'integer_array': Parameter.Type.INTEGER_ARRAY,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
    'string_array': Parameter.Type.STRING_ARRAY,
}


def parameter_descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ROS descriptor of a config field: its description, range and choices."""
    desc = ParameterDescriptor(description=spec.description)
    if spec.range is not None and spec.kind == 'double':
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]), to_value=float(spec.range[1]))]
    elif spec.range is not None and spec.kind == 'integer':
        desc.integer_range = [IntegerRange(from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    if spec.choices is not None:
        desc.additional_constraints = f'one of {", ".join(spec.choices)}'
    return desc


def declare_parameters(node: Node, config_type: type) -> dict[str, Any]:
    """Declare one parameter per field of a config dataclass (see pipeline.parameters); their values.

    Sequence fields are declared by type (so an empty default can be overridden) and come back
    as tuples. Validation is the dataclass's: build it from the returned values.
    """
    values: dict[str, Any] = {}
    for spec in parameter_specs(config_type):
        desc = parameter_descriptor(spec)
        if spec.kind in _ARRAY_TYPES:
            value = node.declare_parameter(spec.name, _ARRAY_TYPES[spec.kind], desc).value
            values[spec.name] = tuple(spec.default if value is None else value)
        else:
            values[spec.name] = node.declare_parameter(spec.name, spec.default, desc).value
    return values


def declare_config(node: Node, config_type: type) -> Any:
    """Declare the parameters of ``config_type`` (:func:`declare_parameters`) and build it from them.

    Raises:
        NodeError: a value of the wrong type or one the dataclass rejects, in one line naming the
            node and the parameter.
    """
    from rclpy.exceptions import ParameterException

    try:
        # Every node's parameter ``executor``; its default is the node class's EXECUTOR (run_node spins with it).
        kind = node.declare_parameter(
            'executor', str(getattr(node, 'EXECUTOR', 'multi')),
            ParameterDescriptor(description='rclpy executor spinning this node: multi, single or events',
                                read_only=True)).value
        node.executor_kind = check_executor(kind)
        return config_type(**declare_parameters(node, config_type))
    except (ParameterException, MocapError) as err:
        msg = f'{node.get_name()}: bad parameter: {err}'
        raise NodeError(msg) from err


def ns_to_time(stamp_ns: int) -> Time:
    """Return a builtin_interfaces/Time for a stamp (ns)."""
    sec, nanosec = ns_to_sec_nsec(stamp_ns)
    return Time(sec=sec, nanosec=nanosec)


def time_to_ns(stamp: Any) -> int:
    """Return the stamp (ns) of a builtin_interfaces/Time."""
    return sec_nsec_to_ns(stamp.sec, stamp.nanosec)


_RELIABILITY = {
    'reliable': ReliabilityPolicy.RELIABLE,
    'best_effort': ReliabilityPolicy.BEST_EFFORT,
    'system_default': ReliabilityPolicy.SYSTEM_DEFAULT,
}
_DURABILITY = {
    'volatile': DurabilityPolicy.VOLATILE,
    'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
    'system_default': DurabilityPolicy.SYSTEM_DEFAULT,
}
_HISTORY = {
    'keep_last': HistoryPolicy.KEEP_LAST,
    'keep_all': HistoryPolicy.KEEP_ALL,
    'system_default': HistoryPolicy.SYSTEM_DEFAULT,
}


def qos_from_rosbags(profiles: Sequence[Any], *, default_depth: int = 10) -> QoSProfile:
    """Return the rclpy profile to offer for a topic recorded with rosbags ``Qos`` profiles.

    Like ``ros2 bag play``: reliable and transient-local only if every recorded
    publisher offered them; history keep-last with the largest recorded depth.
    Deadline, lifespan and liveliness keep rclpy's defaults.

    Args:
        profiles: ``Connection.ext.offered_qos_profiles`` (rosbags ``Qos`` records).
        default_depth: Depth when no profile or depth is recorded.
    """
    if not profiles:
        return QoSProfile(depth=default_depth, reliability=ReliabilityPolicy.RELIABLE)
    reliable = all(p.reliability.name == 'RELIABLE' for p in profiles)
    transient = all(p.durability.name == 'TRANSIENT_LOCAL' for p in profiles)
    depth = max([int(p.depth) for p in profiles] + [0]) or default_depth
    return QoSProfile(
        depth=depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def qos_to_rosbags(profile: QoSProfile) -> Any:
    """Return a rosbags ``Qos`` record of an rclpy profile (to store in bag metadata)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def duration(value: Any) -> QosTime:
        ns = int(value.nanoseconds) if hasattr(value, 'nanoseconds') else 0
        sec, nsec = divmod(ns, 1_000_000_000)
        return QosTime(sec, nsec)

    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def qos_from_dict(entry: dict[str, Any], *, where: str) -> QoSProfile:
    """Return a profile from a ``ros2 bag`` QoS override entry.

    Args:
        entry: ``{history, depth, reliability, durability}`` (names as in rosbag2's
            ``--qos-profile-overrides-path`` YAML; missing keys keep defaults).
        where: Text naming the file and topic, for error messages.

    Raises:
        NodeError: An unknown policy name.
    """
    try:
        return QoSProfile(
            depth=int(entry.get('depth', 10)),
            history=_HISTORY[str(entry.get('history', 'keep_last')).lower()],
            reliability=_RELIABILITY[str(entry.get('reliability', 'reliable')).lower()],
            durability=_DURABILITY[str(entry.get('durability', 'volatile')).lower()],
        )
    except (KeyError, ValueError, TypeError) as err:
        msg = f'{where}: bad QoS entry {entry!r}: {err}'
        raise NodeError(msg) from err


def closing_logger(node: Node) -> Any:
    """The node's logger, or after shutdown a same-named logger that does not publish to /rosout.

    (After SIGINT the context is gone; the node logger would report that it cannot publish.)
    """
    if node.context.ok():
        return node.get_logger()
    return rclpy.logging.get_logger(f'constrained_mocap_ros.{node.get_name()}')


#: The executor kinds of :func:`make_executor` (node parameter ``executor``).
EXECUTORS = ('multi', 'single', 'events')


def check_executor(kind: str) -> str:
    """``kind`` if it is one of :data:`EXECUTORS`.

    Raises:
        NodeError: naming the parameter ``executor``.
    """
    if kind not in EXECUTORS:
        msg = f'parameter executor: {kind!r} is not multi, single or events'
        raise NodeError(msg)
    return kind


def make_executor(kind: str, threads: int = 2) -> Any:
    """The executor ``kind``: ``multi`` (rclpy's MultiThreadedExecutor with ``threads``), ``single``, or
    ``events`` (rclpy.experimental.EventsExecutor: one thread, the wait set kept in C++; where this
    rclpy has none, the SingleThreadedExecutor).

    Measured with the recorder at 50 Hz (tiny messages, 10 s of the process's CPU time): 2.36 s with
    ``multi``, 0.64 with ``single``, 0.22 with ``events`` (2026-12-23; README, recorder).
    """
    if check_executor(kind) == 'multi':
        return MultiThreadedExecutor(num_threads=threads)
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor()
    return SingleThreadedExecutor()


class StopSignals:
    """SIGINT/SIGTERM for a node that finishes its work in progress on a stop.

    rclpy's own handlers shut the context down at the signal, so a node's ``close()`` can no
    longer publish: the tracker lost the frame set it was tracking. Installed instead of them
    (``rclpy.init(signal_handler_options=NO)``), the first signal while the node spins only asks
    the spin loop to end (:attr:`requested`) and the context stays up through ``close()``; a
    second signal sets :attr:`hurry` (``close()`` stops waiting) and a third, or any signal before
    the node spins, raises KeyboardInterrupt as Python's default does.
    """

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.hurry = threading.Event()
        self.spinning = False
        #: Name of the first signal received ('' before one came).
        self.name = ''

    def install(self) -> None:
        """Handle SIGINT and SIGTERM in this process (call from the main thread)."""
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        if not self.spinning and not self.requested.is_set():
            raise KeyboardInterrupt
        if not self.requested.is_set():
            self.name = signal.Signals(signum).name
            self.requested.set()
        elif not self.hurry.is_set():
            self.hurry.set()
        else:
            raise KeyboardInterrupt


def finish_on_stop(worker: Any, stops: StopSignals | None, timeout: float, log: Any) -> Any:
    """Close a node's :class:`~constrained_mocap_ros.pipeline.set_worker.SetWorker` at its stop, and log it.

    After a signal (``stops.requested``) the set in progress is finished first, up to ``timeout``
    s or until a second signal (``stops.hurry``); the sets still waiting are dropped. Logs the
    request, whether the set in progress was published, and how many sets were dropped.

    Returns:
        The worker's :class:`~constrained_mocap_ros.pipeline.set_worker.StopSummary`.
    """
    if stops is not None and stops.requested.is_set():
        log.info(f'{stops.name}: stopping; the frame set in progress is finished first '
                 f'(up to stop_timeout {timeout:g} s; signal again to stop at once)')
    summary = worker.close(timeout=timeout, give_up=stops.hurry if stops is not None else None)
    if summary.in_progress is not None:
        stamp = summary.in_progress.stamp_ns
        if summary.finished:
            log.info(f'stopped after the frame set in progress ({stamp}) was tracked and published')
        else:
            log.warning(f'frame set {stamp} was still being tracked at the stop: not published '
                        f'(stop_timeout {timeout:g} s, or a second signal)')
    if summary.dropped:
        log.info(f'{summary.dropped} frame sets waiting at the stop were dropped')
    return summary


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None, *, threads: int = 2,
             executor: str = 'multi') -> int:
    """Run one node until shutdown: the ``main()`` of every executable.

    Args:
        factory: Builds the node (after ``rclpy.init``). A node may define ``close()``
            (called before destruction, also on SIGINT/SIGTERM) and ``done`` (an
            object with ``is_set()``; the spin ends when it is set).
        args: Command-line arguments incl. ``--ros-args``; ``None`` means ``sys.argv``.
        threads: Executor threads (``multi``).
        executor: :func:`make_executor`'s kind when the node has no ``executor_kind`` (set by
            :func:`declare_config` from the node's ``executor`` parameter).

    A factory with ``FINISH_ON_STOP = True`` gets :class:`StopSignals` (passed to it as
    ``node.stop_signals`` before ``close()``): its ``close()`` runs with the context up after a
    SIGINT/SIGTERM, so it can still publish what it was working on.

    Returns:
        Exit status: 0, 1 when the node could not start (the error is logged), else the node's
        ``exit_status`` after ``close()`` (e.g. :data:`~constrained_mocap_ros.pipeline.node_configs.NO_OUTPUT_STATUS`).
    """
    stops = StopSignals() if getattr(factory, 'FINISH_ON_STOP', False) else None
    if stops is None:
        rclpy.init(args=args)
    else:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        stops.install()
    node = None
    status = 0
    try:
        node = factory()
        if stops is not None:
            node.stop_signals = stops
        spinner = make_executor(getattr(node, 'executor_kind', executor), threads)
        spinner.add_node(node)
        done = getattr(node, 'done', None)
        if stops is not None:
            stops.spinning = True
        while rclpy.ok() and (done is None or not done.is_set()) and (stops is None or not stops.requested.is_set()):
            try:
                spinner.spin_once(timeout_sec=0.1)
            except RCLError:
                # SIGINT/SIGTERM shut the context down between the check and the spin (its wait
                # could not make its timer: "the given context is not valid"): that is the stop.
                if rclpy.ok():
                    raise
                break
        status = int(getattr(node, 'exit_status', 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except MocapError as err:
        # A start-up error (bad parameter or file): one clear line, exit status 1.
        rclpy.logging.get_logger('constrained_mocap_ros').fatal(str(err))
        status = 1
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            # close() may decide the status (the tracker: frame sets came but none was tracked).
            status = status or int(getattr(node, 'exit_status', 0))
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return status


def exit_with(status: int) -> None:
    """Exit the process with ``status`` (console entry points return None on success)."""
    if status:
        sys.exit(status)
