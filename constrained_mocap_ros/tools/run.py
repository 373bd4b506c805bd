"""``constrained-mocap run``: start the node pipeline as separate processes (a ``ros2 launch`` stand-in).

Replay: ``constrained-mocap run --bag BAG --record OUT`` starts the recorder, the tracker
(``mode: replay``, model/rig/initial pose from the bag unless given, ``compressed:=true`` when
the bag's cameras carry JPEG images: :func:`bag_images_compressed`) and the bag_player
(flow control on the tracker's acks, so no frame set is lost), waits until the player
has played the bag and the tracker acknowledged every frame set, then stops the tracker
and the recorder with SIGINT (the recorder flushes) and exits with the worst status.

Live: ``constrained-mocap run --source cam0=/dev/video0 --source cam1=clip.mp4 --model M
--rig R [--record OUT]`` starts camera_ingest (all sources in lockstep), the tracker in
``mode: live`` (drops the oldest frame sets when behind, and counts them) and, with
``--record``, the recorder; it runs until SIGINT/SIGTERM, ``--duration`` or the end of
file sources. With ``--in-process`` the tracker reads the ``--source`` cameras itself (its
``sources`` parameter; no camera_ingest, no images on DDS) until ``--duration`` or a signal.

SIGINT/SIGTERM to the launcher are forwarded (SIGINT) to every node. Every node gets
the launcher's environment; ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to LOCALHOST and
a missing ``ROS_DOMAIN_ID`` is set to a per-run value, so nothing leaves the machine
unless the caller says so. Unless the caller names a Fast DDS profile file, the nodes get
:data:`FASTDDS_PROFILE` (:func:`fastdds_profile_file`): reliable writers send a heartbeat
every 100 ms instead of every 3 s, so a lost image (several raw images of one frame set
overflow Fast DDS's 512 KB shared-memory segment) is repaired in ~0.1 s, not in ~3 s, which
also split replayed frame sets at the 3 s partial timeout. This module does not import rclpy.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from constrained_mocap_ros.bag.topics import DEFAULT_RECORD_TOPICS, JOINT_STATES_TOPIC, TRACKER_ACK_TOPIC, TRACKER_OUTPUTS
from constrained_mocap_ros.errors import MocapError
from constrained_mocap_ros.pipeline.node_configs import NO_OUTPUT_STATUS
from constrained_mocap_ros.sync import DEFAULT_SLOP_S

__all__ = ['DEFAULT_RECORD_TOPICS', 'FASTDDS_PROFILE', 'RunError', 'add_parser', 'bag_images_compressed',
           'fastdds_profile_file', 'keypoint_detector_parameters', 'node_command', 'node_environment', 'run',
           'tracker_overrides',
           'tracker_parameters', 'tracker_slop_s']

#: Partial-set timeout of the tracker in replay (s). The player sends one frame set and waits
#: for its ack, so a camera is missing only where the bag lacks its frame; a long wait costs
#: only those frames, while the live default (0.3 s) let a loaded machine split a set.
REPLAY_PARTIAL_TIMEOUT_S = 3.0
#: Longest wait of a replayed frame set for its keypoints (s): the player waits for the tracker's
#: ack, so a slow detector only slows the replay; a long wait loses no keypoints.
REPLAY_KEYPOINT_TIMEOUT_S = 10.0
#: The tracker's ``keypoint_weight`` with ``run --keypoints`` unless ``--set`` gives one (README, Keypoints).
RUN_KEYPOINT_WEIGHT = 0.3
#: Fast DDS profile of the node processes: only the heartbeat period of every data writer
#: (no transport, peer or discovery setting: DDS stays where ROS_AUTOMATIC_DISCOVERY_RANGE puts
#: it). A reliable reader asks for a lost sample only after the writer's next heartbeat, 3 s by
#: default; the player sends nothing more until the set is acknowledged, so each loss cost ~3 s.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by constrained-mocap run: reliable writers repair a lost sample within ~0.1 s. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="constrained_mocap_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


class RunError(MocapError):
    """The pipeline could not be started or a node failed."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``run`` subcommand."""
    p = subparsers.add_parser(
        'run',
        help='run bag_player/camera_ingest -> tracker -> recorder as separate ROS 2 processes',
        description='Start the live pipeline as separate processes (like ros2 launch). Replay a bag with '
        '--bag, or ingest cameras with --source NAME=SOURCE; record the outputs with --record.',
    )
    p.add_argument('--bag', help='bag to replay (with flow control: no frame set is lost)')
    p.add_argument('--source', action='append', default=[], metavar='NAME=SOURCE',
                   help='live camera source (V4L2 index or /dev/videoN, video file, image folder); repeatable')
    p.add_argument('--in-process', action='store_true',
                   help='live: the tracker reads the --source cameras itself (no camera_ingest, no images on '
                   'DDS: for rigs where image transport is the limit); runs until --duration or a signal')
    p.add_argument('--camera-info', action='append', default=[], metavar='NAME=URL',
                   help='calibration YAML URL for a live camera; repeatable')
    p.add_argument('--record', metavar='OUT', help='record the tracker outputs into this new bag')
    p.add_argument('--record-topics', nargs='+', default=list(DEFAULT_RECORD_TOPICS), metavar='TOPIC',
                   help=f'topics to record (default: {" ".join(DEFAULT_RECORD_TOPICS)})')
    p.add_argument('--params', action='append', default=None, metavar='YAML',
                   help="tracker parameter file (ROS --params-file), repeatable; default: the package's "
                   'config/tracker.yaml and config/tracker_node.yaml')
    p.add_argument('--model', help='model name or YAML (default: from the bag)')
    p.add_argument('--rig', help='rig name or YAML (default: from the bag)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override one tracker parameter (YAML value; KEY:=VALUE also works), repeatable: the '
                   'core parameters as on `track --set` and the tracker node parameters (e.g. tf_mode=root); '
                   'checked before any node starts')
    p.add_argument('--keypoints', metavar='SRC',
                   help='also run the keypoint_detector node with this source (blazepose, simulated = the bag\'s '
                   'ground truth projected with noise, or a folder of OpenPose JSON files) and feed its '
                   '/<camera>/keypoints to the tracker (keypoint_set, keypoint_weight 0.3 unless --set gives one)')
    p.add_argument('--keypoint-every', type=int, default=1, metavar='K',
                   help='with --keypoints: detect every K-th frame set (default 1: every one)')
    p.add_argument('--rate', type=float, default=1.0, help='replay rate factor (default 1)')
    p.add_argument('--fps', type=float, default=30.0, help='live ingest rate (Hz, default 30)')
    p.add_argument('--duration', type=float, default=0.0, help='live: stop after this many seconds (0: never)')
    p.add_argument('--ack-window', type=int, default=2,
                   help='replay: frame sets in flight (default 2: the next set is published and decoded '
                   'while one is tracked; replay never drops)')
    p.add_argument('--use-sim-time', action='store_true', help='replay: player publishes /clock, nodes use it')
    p.add_argument('--timeout', type=float, default=0.0, help='give up after this many seconds (0: never)')
    p.add_argument('--log-dir', help='write each node\'s output to LOG_DIR/<node>.log (default: inherit)')
    p.add_argument('--no-progress', action='store_true', help='replay: no progress bar')
    p.add_argument('--write-params', metavar='DIR',
                   help='write tracker.yaml and tracker_node.yaml with the dataclass defaults into DIR and exit')
    return p


def node_command(name: str, params: list[str], *, params_files: list[str] = ()) -> list[str]:
    """Command line of one node: ``python -P -m constrained_mocap_ros.nodes.<name> --ros-args ...``.

    ``-P``: the working directory is not put first on ``sys.path``, so a launcher started inside
    another checkout (which has its own ``constrained_mocap_ros/`` folder) still runs the nodes of
    the package it belongs to.
    """
    cmd = [sys.executable, '-P', '-m', f'constrained_mocap_ros.nodes.{name}', '--ros-args']
    for params_file in params_files:
        cmd += ['--params-file', params_file]
    for item in params:
        cmd += ['-p', item]
    return cmd


def _yaml_list(items: list[str]) -> str:
    return '[' + ', '.join(f"'{i}'" for i in items) + ']'


def fastdds_profile_file() -> Path:
    """Write :data:`FASTDDS_PROFILE` to a new private file in the temp directory; returns its path.

    The name is random and the file is created exclusively with mode 0600 (``tempfile.mkstemp``):
    a fixed name in a shared ``/tmp`` could be created first, or replaced by a symlink, by
    another user, whose profile the nodes would then load. The caller removes the file
    (``run`` does when it ends).
    """
    fd, name = tempfile.mkstemp(prefix='constrained_mocap_ros_fastdds_', suffix='.xml')
    with os.fdopen(fd, 'w', encoding='utf-8') as fh:
        fh.write(FASTDDS_PROFILE)
    return Path(name)


def node_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of the node processes: ``base`` (default ``os.environ``) plus the DDS settings.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to LOCALHOST, an empty ``ROS_DOMAIN_ID`` becomes a
    per-run value, and with Fast DDS (the default RMW) and no profile file of the caller's,
    ``FASTRTPS_DEFAULT_PROFILES_FILE`` names a new :func:`fastdds_profile_file` (the caller removes it).
    """
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if not env.get('ROS_DOMAIN_ID'):
        env['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 1)
    fastdds = env.get('RMW_IMPLEMENTATION', '') in ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
    if fastdds and not (env.get('FASTRTPS_DEFAULT_PROFILES_FILE') or env.get('FASTDDS_DEFAULT_PROFILES_FILE')):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(fastdds_profile_file())
    return env


def _default_params() -> list[str]:
    try:
        from constrained_mocap_ros.paths import share_dir
    except ImportError:
        share_dir = None
    candidates = []
    if share_dir is not None:
        try:
            candidates.append(Path(share_dir()) / 'config' / 'tracker.yaml')
        except Exception:  # noqa: BLE001 - fall back to the source tree
            pass
    candidates.append(Path(__file__).resolve().parents[2] / 'config' / 'tracker.yaml')
    for path in candidates:
        if path.is_file():
            return [str(path), str(path.with_name('tracker_node.yaml'))]
    return []


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the launcher dies (Linux ``PR_SET_PDEATHSIG``).

    The nodes run in their own session, so without this a launcher killed with SIGKILL would
    leave them running on its ROS domain.
    """
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the nodes outlive a killed launcher


class _Pipeline:
    def __init__(self, env: dict[str, str], log_dir: str | None) -> None:
        self.env = env
        self.log_dir = Path(log_dir) if log_dir else None
        if self.log_dir:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}
        self.stopping = False

    def start(self, name: str, cmd: list[str]) -> subprocess.Popen:
        out = None
        if self.log_dir:
            out = (self.log_dir / f'{name}.log').open('w', encoding='utf-8')
        # Own session: a Ctrl-C in the terminal reaches only the launcher, which stops the nodes in
        # order (player first, recorder last) instead of every node at once with tracebacks.
        proc = subprocess.Popen(cmd, env=self.env, stdout=out, stderr=subprocess.STDOUT if out else None,
                                start_new_session=True, preexec_fn=_die_with_parent)
        self.procs[name] = proc
        print(f'[run] started {name} (pid {proc.pid})', file=sys.stderr)
        return proc

    def stop(self, name: str, timeout: float = 15.0) -> int | None:
        proc = self.procs.get(name)
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                print(f'[run] {name} did not stop within {timeout} s; killing it', file=sys.stderr)
                proc.kill()
                proc.wait()
        return proc.returncode

    def any_failed(self) -> str | None:
        for name, proc in self.procs.items():
            code = proc.poll()
            if code not in (None, 0):
                return name
        return None


def run(args: argparse.Namespace) -> int:
    """Run the pipeline; returns 0 if every node exited cleanly."""
    if args.write_params:
        return _write_params(Path(args.write_params))
    if bool(args.bag) == bool(args.source):
        raise RunError('run: give either --bag BAG (replay) or one or more --source NAME=SOURCE (live)')
    if args.source and not (args.model and args.rig):
        print('[run] no --model/--rig: the tracker waits for them on /mocap/model and /mocap/rig '
              '(latched std_msgs/String) and drops frame sets until both arrived', file=sys.stderr)
    env = node_environment()
    own_profile = env.get('FASTRTPS_DEFAULT_PROFILES_FILE') if 'FASTRTPS_DEFAULT_PROFILES_FILE' not in os.environ else None
    params_files = args.params or _default_params()
    pipe = _Pipeline(env, args.log_dir)
    received: list[int] = []

    def forward(signum: int, _frame: Any) -> None:
        received.append(signum)
        pipe.stopping = True

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    print(
        f'[run] ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]} '
        f'ROS_AUTOMATIC_DISCOVERY_RANGE={env["ROS_AUTOMATIC_DISCOVERY_RANGE"]} '
        f'FASTRTPS_DEFAULT_PROFILES_FILE={env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")} params={params_files}',
        file=sys.stderr,
    )
    started = time.monotonic()
    statuses: dict[str, int | None] = {}
    progress: _ReplayProgress | None = None
    failures: list[str] = []  # why the run failed although every node exited 0
    try:
        if args.bag:
            # Absolute: the nodes need not share the launcher's working directory.
            args.bag = str(Path(args.bag).resolve())
        tracker_params = tracker_parameters(args)  # reads the bag: fails before any node starts
        detector_params = keypoint_detector_parameters(args, params_files)
        if detector_params and args.in_process:
            raise RunError('run: --keypoints needs image topics; with --in-process the tracker reads the cameras and publishes none')
        if args.record:
            if Path(args.record).exists():
                msg = f'run: --record {args.record} already exists'
                raise RunError(msg)
            pipe.start('recorder', node_command('recorder', [f'output:={args.record}', f'topics:={_yaml_list(args.record_topics)}']))
        if detector_params:
            pipe.start('keypoint_detector', node_command('keypoint_detector', detector_params))
        names, sources = [], []
        for item in args.source:
            name, sep, spec = item.partition('=')
            if not sep or not name or not spec:
                msg = f'run: --source {item!r} is not NAME=SOURCE'
                raise RunError(msg)
            names.append(name)
            sources.append(spec)
        if args.in_process:
            if args.bag:
                raise RunError('run: --in-process reads the --source cameras in the tracker; it does not replay a --bag')
            tracker_params += [f'cameras:={_yaml_list(names)}', f'sources:={_yaml_list(sources)}',
                               f'source_rate:={float(args.fps)}']
        pipe.start('tracker', node_command('tracker', tracker_params, params_files=params_files))
        if args.in_process:
            source = pipe.procs['tracker']  # the tracker is its own source: wait for it (or the duration)
        elif args.bag:
            progress = _ReplayProgress(args.bag, enabled=not args.no_progress)
            player_params = [
                f'bag:={args.bag}', f'rate:={float(args.rate)}', f'ack_topic:={TRACKER_ACK_TOPIC}',
                f'ack_window:={int(args.ack_window)}', 'wait_for_subscribers:=' + str(1 + bool(detector_params)),
                'subscriber_timeout:=60.0', 'ack_timeout:=30.0', 'reliable:=true',
                # The player's frame sets are the tracker's: a jittered bag's images of one set in flight.
                f'flow_slop:={tracker_slop_s(params_files, args.set)}',
            ]
            if progress.path is not None:
                player_params.append(f'progress_file:={progress.path}')
            if args.use_sim_time:
                # The tracker, and the recorder when it records /clock, must see the clock first.
                player_params += ['clock:=true', f'clock_subscribers:={1 + ("/clock" in args.record_topics and bool(args.record))}']
            source = pipe.start('bag_player', node_command('bag_player', player_params))
        else:
            infos = dict(i.partition('=')[::2] for i in args.camera_info)
            ingest_params = [
                f'cameras:={_yaml_list(names)}', f'sources:={_yaml_list(sources)}', f'rate:={float(args.fps)}',
                f'camera_info_urls:={_yaml_list([infos.get(n, "") for n in names])}',
                # The tracker subscribes once it is up: sources shorter than its start-up are not lost.
                'wait_for_subscribers:=' + str(1 + bool(detector_params)), 'subscriber_timeout:=60.0',
                # At the end of the sources, exit once the tracker answered the last set (not mid-set).
                f'ack_topic:={TRACKER_ACK_TOPIC}',
            ]
            source = pipe.start('camera_ingest', node_command('camera_ingest', ingest_params))
        # Wait for the source to finish (player: bag played and acknowledged), a signal,
        # the duration, the timeout or a failing node.
        while source.poll() is None and not pipe.stopping:
            failed = pipe.any_failed()
            if failed:
                print(f'[run] {failed} exited with status {pipe.procs[failed].returncode}', file=sys.stderr)
                failures.append(f'{failed} failed')
                break
            elapsed = time.monotonic() - started
            if args.duration and not args.bag and elapsed > args.duration:
                break
            if args.timeout and elapsed > args.timeout:
                print(f'[run] timeout after {args.timeout} s', file=sys.stderr)
                failures.append(f'timeout after {args.timeout} s' + (' before the bag was played' if args.bag else ''))
                break
            if progress is not None:
                progress.update()
            time.sleep(0.05)
        source_name = 'bag_player' if args.bag else 'tracker' if args.in_process else 'camera_ingest'
        if not args.in_process:
            statuses[source_name] = pipe.stop(source_name)
        if not args.bag:
            time.sleep(0.5)  # let the tracker finish the sets already queued
        statuses['tracker'] = pipe.stop('tracker')
        if detector_params:
            statuses['keypoint_detector'] = pipe.stop('keypoint_detector')
        if args.record:
            time.sleep(0.3)  # the last outputs are in flight on reliable topics
            statuses['recorder'] = pipe.stop('recorder')
    finally:
        if progress is not None:
            progress.close()
        for name in list(pipe.procs):
            if pipe.procs[name].poll() is None:
                pipe.stop(name, timeout=5.0)
        for s, handler in old.items():
            signal.signal(s, handler)
        if own_profile:
            Path(own_profile).unlink(missing_ok=True)
    summary: dict[str, Any] = {'statuses': statuses, 'seconds': round(time.monotonic() - started, 2)}
    if args.record and Path(args.record).exists():
        summary['recorded'] = _message_counts(Path(args.record))
        if args.bag and not received and summary['recorded'].get(JOINT_STATES_TOPIC, 0) == 0:
            failures.append(f'the tracker published no pose ({JOINT_STATES_TOPIC} recorded 0 messages)')
    if statuses.get('tracker') == NO_OUTPUT_STATUS:
        failures.append('the tracker published no pose (every frame set failed)')
    bad = [n for n, code in statuses.items() if code not in (0, None)]
    failures += [f'{n} exited with status {statuses[n]}' for n in bad]
    summary['failures'] = failures
    print(json.dumps(summary, indent=2))
    if failures:
        print(f'[run] failed: {"; ".join(failures)}', file=sys.stderr)
        return 1
    # Interrupted (Ctrl-C, SIGTERM) with every node stopped cleanly: 130 like a shell.
    return 130 if received else 0


class _ReplayProgress:
    """A tqdm bar of the frame sets the tracker acknowledged, read from the player's ``progress_file``.

    The total is the bag's image count of its first rig camera (as ``track`` counts it).
    """

    def __init__(self, bag: str, *, enabled: bool) -> None:
        self.path: Path | None = None
        self._bar = None
        if not enabled:
            return
        from tqdm import tqdm

        from constrained_mocap_ros.bag import BagReader, image_topic

        with BagReader(bag) as reader:
            rig = reader.rig()
            counts = reader.message_counts()
            cameras = rig.names if rig is not None else reader.camera_names()
        total = None
        if cameras:
            total = counts.get(image_topic(cameras[0])) or counts.get(image_topic(cameras[0], compressed=True))
        self._dir = tempfile.TemporaryDirectory(prefix='constrained_mocap_run_')
        self.path = Path(self._dir.name) / 'acknowledged'
        self._bar = tqdm(total=total, unit='frame', desc='run', file=sys.stderr)

    def update(self) -> None:
        """Move the bar to the count in the file (missing or half-written: no change)."""
        if self._bar is None:
            return
        try:
            count = int(self.path.read_text(encoding='utf-8'))
        except (OSError, ValueError):
            return
        if count > self._bar.n:
            self._bar.update(count - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self.update()
            self._bar.close()
            self._dir.cleanup()
            self._bar = None


def tracker_parameters(args: argparse.Namespace) -> list[str]:
    """The tracker's ``-p name:=value`` items for a ``run`` command line (``args`` as parsed).

    In replay the tracker subscribes to the image transport the bag carries
    (:func:`bag_images_compressed`); ``--set`` items come last and win.

    Raises:
        RunError: the bag mixes raw-only and JPEG-only cameras.
    """
    params = [
        f'mode:={"replay" if args.bag else "live"}',
        f'wait_for_output_subscribers:={1 if args.record else 0}',
        f'wait_for_outputs:={_yaml_list([t for t in args.record_topics if t in TRACKER_OUTPUTS] or [JOINT_STATES_TOPIC])}',
        f'ack_topic:={TRACKER_ACK_TOPIC}',
    ]
    if args.model:
        params.append(f'model:={args.model}')
    if args.rig:
        params.append(f'rig:={args.rig}')
    if args.bag:
        params += [f'description_bag:={args.bag}', 'image_reliability:=reliable',
                   f'partial_timeout:={REPLAY_PARTIAL_TIMEOUT_S}']
        if bag_images_compressed(args.bag):
            params.append('compressed:=true')
    if args.use_sim_time:
        params.append('use_sim_time:=true')
    kset = _keypoint_set(args) if getattr(args, 'keypoints', None) else ''
    if kset:
        params.append(f'keypoint_set:={kset}')
        if args.bag:
            params.append(f'keypoint_timeout:={REPLAY_KEYPOINT_TIMEOUT_S}')
        if not any(item.partition('=')[0].partition(':')[0].strip() == 'keypoint_weight' for item in args.set):
            params.append(f'keypoint_weight:={RUN_KEYPOINT_WEIGHT}')
    # What the command line gives the node besides --set, for the checks that span parameters.
    given = {'sources': tuple(i.partition('=')[2] for i in args.source) if getattr(args, 'in_process', False) else (),
             'keypoint_set': kset}
    return params + tracker_overrides(args.set, given)


def _run_cameras(args: argparse.Namespace) -> list[str]:
    """The cameras of a run: the --source names, else the replayed bag's rig (or its image topics)."""
    if not args.bag:
        return [item.partition('=')[0] for item in args.source]
    from constrained_mocap_ros.bag import BagReader

    with BagReader(args.bag) as reader:
        rig = reader.rig()
        return list(rig.names) if rig is not None else list(reader.camera_names())


def _keypoint_set(args: argparse.Namespace) -> str:
    from constrained_mocap_ros.pipeline.keypoint_detection import source_keypoint_set

    try:
        return source_keypoint_set(args.keypoints, _run_cameras(args))
    except MocapError as err:
        msg = f'run --keypoints: {err}'
        raise RunError(msg) from err


def keypoint_detector_parameters(args: argparse.Namespace, params_files: list[str]) -> list[str]:
    """The keypoint_detector's ``-p`` items for ``run --keypoints`` ([] without it).

    Replay: every due set detected in order (``mode:=replay``), reliable images as the tracker
    takes them, the bag as the simulated source's ground truth; live: the newest due set only.

    Raises:
        RunError: --keypoint-every below 1, or a source that is none of the known kinds.
    """
    if not getattr(args, 'keypoints', None):
        return []
    if args.keypoints == 'simulated' and not args.bag:
        raise RunError('run: --keypoints simulated projects a bag\'s ground truth: it needs --bag')
    if int(args.keypoint_every) < 1:
        msg = f'run: --keypoint-every must be >= 1, got {args.keypoint_every}'
        raise RunError(msg)
    source = args.keypoints if args.keypoints in ('simulated',) or not Path(args.keypoints).is_dir() \
        else str(Path(args.keypoints).resolve())
    _keypoint_set(args)  # a bad source fails before any node starts
    params = [f'cameras:={_yaml_list(_run_cameras(args))}', f'source:={source}', f'every_k:={int(args.keypoint_every)}',
              f'mode:={"replay" if args.bag else "live"}', f'slop:={tracker_slop_s(params_files, args.set)}']
    if args.bag:
        params += [f'description_bag:={args.bag}', 'image_reliability:=reliable',
                   f'partial_timeout:={REPLAY_PARTIAL_TIMEOUT_S}']
        if bag_images_compressed(args.bag):
            params.append('compressed:=true')
    return params


def tracker_overrides(items: list[str], given: dict[str, Any] | None = None) -> list[str]:
    """The ``-p name:=value`` items of ``--set KEY=VALUE`` items, in each parameter's ROS type.

    Keys are the tracker core's (TrackerConfig, as on ``track --set``) and the tracker node's
    (TrackerNodeConfig) parameters; the values are checked by those dataclasses here, so a bad
    one fails before any node starts. ``given``: node parameters the command line sets otherwise
    (e.g. ``sources`` of ``--in-process``), under the ``--set`` ones for the checks that span
    parameters (``source_scale`` needs ``sources``).

    Raises:
        PipelineError: an unknown key or a value of the wrong type.
        MocapError: a value outside its range or choices.
    """
    import dataclasses

    from constrained_mocap_ros.pipeline import TrackerNodeConfig
    from constrained_mocap_ros.pipeline.parameters import (
        parameter_specs,
        parse_overrides,
        ros_parameter_arguments,
        typed_overrides,
    )
    from constrained_mocap_ros.region import TrackerConfig

    specs = parameter_specs(TrackerConfig) + parameter_specs(TrackerNodeConfig)
    over = typed_overrides(parse_overrides(items, known=[spec.name for spec in specs]), specs)
    node_keys = {f.name for f in dataclasses.fields(TrackerNodeConfig)}
    TrackerConfig.from_mapping({**TrackerConfig().to_dict(), **{k: v for k, v in over.items() if k not in node_keys}},
                               source='--set')
    TrackerNodeConfig(**{**(given or {}), **{k: v for k, v in over.items() if k in node_keys}})
    return ros_parameter_arguments(over, specs)


#: The tracker node's ``slop`` default (s), when neither a parameter file nor ``--set`` gives one.
DEFAULT_TRACKER_SLOP_S = DEFAULT_SLOP_S


def tracker_slop_s(params_files: list[str], sets: list[str]) -> float:
    """The tracker's ``slop`` (s) from its parameter files and ``--set KEY=VALUE`` items (the last one wins).

    Parameter files are read as ROS reads them (``tracker:``, ``/tracker:`` or ``/**:`` then
    ``ros__parameters``); unreadable ones are skipped (the tracker reports them).
    """
    from constrained_mocap_ros.safe_yaml import load_yaml_file

    slop = DEFAULT_TRACKER_SLOP_S
    for name in params_files:
        try:
            data = load_yaml_file(name, what='parameter file') or {}
        except MocapError:
            continue
        for key in ('/**', 'tracker', '/tracker'):
            node = data.get(key) if isinstance(data, dict) else None
            params = node.get('ros__parameters') if isinstance(node, dict) else None
            if isinstance(params, dict) and isinstance(params.get('slop'), (int, float)):
                slop = float(params['slop'])
    from constrained_mocap_ros.pipeline.parameters import parse_overrides

    value = parse_overrides(sets).get('slop', slop)
    return float(value) if isinstance(value, (int, float)) else slop


def bag_images_compressed(bag: str | Path) -> bool:
    """Whether the tracker must subscribe to JPEG images to replay ``bag``.

    The cameras are the bag's rig cameras with images (else every camera with an image topic).
    Raw ``/<cam>/image_raw`` (sensor_msgs/Image) on every camera wins, as in the offline
    ``track``; else ``/<cam>/image_raw/compressed`` (sensor_msgs/CompressedImage) on every camera
    means compressed. A bag without camera images gives False.

    Raises:
        RunError: some cameras have only raw and others only compressed images; the tracker
            takes one transport for all cameras.
        BagError: the bag cannot be read.
    """
    from constrained_mocap_ros.bag import COMPRESSED_IMAGE, IMAGE, BagReader, image_topic

    with BagReader(bag) as reader:
        topics = reader.topics
        present = reader.camera_names()
        rig = reader.rig()
    cameras = [n for n in rig.names if n in present] if rig is not None else present
    raw = [n for n in cameras if topics.get(image_topic(n)) == IMAGE]
    jpeg = [n for n in cameras if topics.get(image_topic(n, compressed=True)) == COMPRESSED_IMAGE]
    if len(raw) == len(cameras):
        return False
    if len(jpeg) == len(cameras):
        return True
    only_raw = sorted(set(raw) - set(jpeg))
    only_jpeg = sorted(set(jpeg) - set(raw))
    msg = (f'run: bag {bag}: cameras {only_raw} have only raw images and {only_jpeg} only JPEG images; '
           'the tracker takes one image transport for all its cameras')
    raise RunError(msg)


def _write_params(folder: Path) -> int:
    from constrained_mocap_ros.pipeline.node_configs import default_parameter_files

    folder.mkdir(parents=True, exist_ok=True)
    for name, text in default_parameter_files().items():
        (folder / name).write_text(text, encoding='utf-8')
        print(folder / name)
    return 0


def _message_counts(path: Path) -> dict[str, int]:
    try:
        from rosbags.rosbag2 import Reader

        with Reader(path) as reader:
            return {c.topic: c.msgcount for c in reader.connections}
    except Exception as err:  # noqa: BLE001 - the summary must not hide the run's status
        return {'error': str(err)}  # type: ignore[dict-item]
