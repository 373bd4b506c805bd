"""``constrained-mocap bench-nodes``: end-to-end latency and sustained rate of the node pipeline over DDS.

For each camera count (4: lab4 rig + cyclist, 7: outdoor7 rig + snowboarder) and each
mode, it runs camera_ingest (image folders in lockstep, stamped with the current time, played
once in order) -> tracker (``mode: live``: works on the newest set, drops older ones, degrades
when behind) -> recorder as separate processes on loopback DDS, then reads the recorded bag:

* the frames are a synthetic bag rendered at the ingest rate (``--fps``) with
  ``fps * (warmup + seconds) + 1`` frame sets, so the motion is played as recorded, at its speed,
  without looping;
* latency: recorder receive time of each ``/joint_states`` minus its header stamp
  (the images' ingest time), i.e. image stamp -> result delivered to a subscriber (ms; median, p95);
* tracked rate: ``/joint_states`` messages per second after the warm-up; dropped sets: frame sets
  published minus sets tracked (the ingest's ``/cam0/camera_info`` stamps count what was published);
* live MPJPE: every tracked set is matched to its frame (k-th published set = k-th frame of the bag)
  and compared with the bag's ground truth (mm, joint centres);
* tracker RSS: resident memory of the tracker process and its camera workers at the end (MB);
* the tracker's own latency from its last ``/diagnostics``.

Modes: ``core`` runs the real tracker core; ``transport`` runs the tracker node with
``dry_run`` (decode + validate + sync, no core), which bounds what DDS and the node
plumbing cost; its latency is measured on the diagnostics (no /joint_states in dry runs);
``in_process`` runs no camera_ingest: the tracker reads the same image folders itself
(parameter ``sources``, paced at ``--fps``), so no image crosses DDS (sets published and
dropped come from the tracker's diagnostics; no live MPJPE: the frames are not matched).

Images come from a synthetic bag (``--bag``, or rendered here with the synth package
when importable) so the core works on realistic frames; otherwise seeded noise.
Prints a table and writes JSON (``--json FILE``, also ``--json-out``). Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from constrained_mocap_ros.video import video_time_ns

__all__ = ['add_parser', 'run']

SETUPS = {4: ('lab4', 'cyclist', 'cyclist'), 7: ('outdoor7', 'snowboarder', 'snowboard')}


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``bench-nodes`` subcommand."""
    p = subparsers.add_parser(
        'bench-nodes',
        help='benchmark end-to-end latency and sustained rate of ingest -> tracker -> recorder over DDS',
        description='Run camera_ingest -> tracker -> recorder over loopback DDS for 4 and 7 cameras and '
        'report image-stamp -> /joint_states latency and the sustained rate (prints + JSON).',
    )
    p.add_argument('--cameras', type=int, nargs='+', default=[4, 7], choices=sorted(SETUPS))
    p.add_argument('--modes', nargs='+', default=['transport', 'core'], choices=['transport', 'core', 'in_process'])
    p.add_argument('--resolution', default='320x240', help='image size WxH (default 320x240)')
    p.add_argument('--fps', type=float, default=30.0, help='ingest rate (Hz, default 30)')
    p.add_argument('--seconds', type=float, default=10.0, help='measured time per run (s, default 10)')
    p.add_argument('--warmup', type=float, default=3.0, help='seconds ignored at the start (default 3)')
    p.add_argument('--frames', type=int, default=0,
                   help='frame sets to render and play (default: fps * (warmup + seconds) + 1)')
    p.add_argument('--bag', help='synthetic bag to take frames from (default: render one, else noise)')
    p.add_argument('--qos', choices=['reliable', 'best_effort'], default='reliable',
                   help='image QoS of ingest and tracker (default reliable)')
    p.add_argument('--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                   help='an extra ROS parameter of one node (camera_ingest, tracker, recorder), repeatable; '
                   'e.g. tracker:executor:=events')
    p.add_argument('--keep', metavar='DIR',
                   help='keep the frames, the nodes\' logs and the recorded bags in this new directory '
                        '(default: a temporary one, removed)')
    p.add_argument('--json', '--json-out', dest='json_out', default='bench_nodes.json', metavar='FILE',
                   help='JSON result file (default bench_nodes.json); --json as for bench solver|tracker')
    return p


def _env() -> dict[str, str]:
    """The nodes' environment of ``constrained-mocap run`` (per-run domain, its Fast DDS profile), loopback only."""
    from constrained_mocap_ros.tools.run import node_environment

    env = node_environment()
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def _frames(n_cams: int, size: tuple[int, int], frames: int, bag: str | None, work: Path,
            fps: float = 100.0) -> tuple[Path, str]:
    """Write per-camera image folders; return (rig yaml path, image source description).

    The images are uncompressed BMP files: a camera hands its driver raw frames, so the readers
    (``camera_ingest``, the tracker's in-process source) should not pay a decoder the rig does
    not have. PNG, as written before, took 8.0 ms to read (``cv2.imread`` + BGR to RGB) a VGA
    image of the cyclist here, BMP 1.4 ms (2026-12-25, 40 images, from the page cache). At 7
    cameras and 100 Hz the PNG reads held the in-process tracker to 19.1 sets/s (p50 95 ms);
    with BMP it tracked 36.9 sets/s (p50 31 ms). At 4 cameras and 30 Hz it made no difference.

    With a synthetic bag, also writes ``initial_pose_<n>.yaml`` (its first ground-truth pose) for
    the tracker, which otherwise starts from the model's neutral pose, never locks on to the
    frames and measures its recovery path instead of tracking.
    """
    import cv2

    from constrained_mocap_ros.camera import load_rig

    rig_name, _, scene = SETUPS[n_cams]
    rig = load_rig(rig_name).scaled_to(*size)
    rig_path = work / f'{rig_name}_{size[0]}x{size[1]}.yaml'
    rig_path.write_text(rig.to_yaml(), encoding='utf-8')
    source = 'noise'
    images: dict[str, list[np.ndarray]] = {c.name: [] for c in rig.cameras}
    bag_path = Path(bag) if bag else None
    if bag_path is None:
        try:
            from dataclasses import replace

            from constrained_mocap_ros.synth.scene import synthesize

            bag_path = work / f'synth_{n_cams}'
            # The rig's rate is the ingest rate: the motion plays at its recorded speed.
            at_fps = replace(load_rig(rig_name), cameras=tuple(replace(c, rate_hz=float(fps)) for c in load_rig(rig_name).cameras))
            synthesize(scene, at_fps, frames, size, bag_path, seed=1)
        except Exception as err:  # noqa: BLE001 - fall back to noise, and say so
            print(f'[bench-nodes] synthetic frames unavailable ({err!r}); using noise', file=sys.stderr)
            bag_path = None
    if bag_path is not None:
        from constrained_mocap_ros.bag import BagReader

        with BagReader(bag_path) as reader:
            for fs in reader.iter_frame_sets(rig.names):
                for name, img in fs.messages.items():
                    if img.shape[:2] == (size[1], size[0]):
                        images[name].append(img)
        source = f'bag {bag_path}'
        _write_initial_pose(bag_path, work / f'initial_pose_{n_cams}.yaml')
    if any(len(v) == 0 for v in images.values()):
        rng = np.random.default_rng(0)
        images = {c.name: [rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8) for _ in range(frames)]
                  for c in rig.cameras}
        source = 'noise'
    for name, imgs in images.items():
        folder = work / 'frames' / str(n_cams) / name
        folder.mkdir(parents=True, exist_ok=True)
        for i, img in enumerate(imgs[:frames]):
            cv2.imwrite(str(folder / f'{i:05d}.bmp'), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return rig_path, source


def _write_initial_pose(bag_path: Path, out: Path) -> None:
    """The bag's first ground-truth pose as an initial-pose file (nothing without ground truth)."""
    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.model.loader import load_model_text
    from constrained_mocap_ros.region import write_initial_pose

    with BagReader(bag_path) as reader:
        model_yaml, _ = reader.description()
        if model_yaml is None or GROUND_TRUTH_JOINT_STATES_TOPIC not in reader.topics:
            return
    model = load_model_text(model_yaml, source=f'{bag_path}:/mocap/model')
    truth = read_pose_track(bag_path, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    if truth:
        write_initial_pose(out, model, truth[min(truth)])


BENCH_NODES = ('camera_ingest', 'tracker', 'recorder')


def node_params(items: list[str]) -> dict[str, list[str]]:
    """``--param NODE:NAME:=VALUE`` items per node.

    Raises:
        SystemExit: an item without ``NODE:`` and ``:=``, or a node this bench does not start.
    """
    out: dict[str, list[str]] = {n: [] for n in BENCH_NODES}
    for item in items:
        node, _, param = item.partition(':')
        if node not in out or ':=' not in param:
            raise SystemExit(f'bench-nodes: --param {item!r}: expected NODE:NAME:=VALUE with NODE one of {", ".join(BENCH_NODES)}')
        out[node].append(param)
    return out


def _node(name: str, params: list[str]) -> list[str]:
    """A node's command line, as ``constrained-mocap run`` builds it."""
    from constrained_mocap_ros.tools.run import node_command

    return node_command(name, params)


def _one_run(n_cams: int, mode: str, rig_path: Path, args: argparse.Namespace, work: Path) -> dict[str, Any]:
    from rosbags.rosbag2 import Reader

    from constrained_mocap_ros.bag import typestore

    env = _env()
    _, model, _ = SETUPS[n_cams]
    names = [f'cam{i}' for i in range(n_cams)]
    out = work / f'rec_{n_cams}_{mode}'
    logs = work / 'logs'
    logs.mkdir(exist_ok=True)
    procs: list[subprocess.Popen] = []
    extra = node_params(args.param)

    def start(name: str, cmd: list[str]) -> subprocess.Popen:
        log = (logs / f'{name}_{n_cams}_{mode}.log').open('w')
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        procs.append(proc)
        return proc

    folders = [str(work / 'frames' / str(n_cams) / n) for n in names]
    # cam0's CameraInfo (same stamp as its image) counts and stamps the published sets.
    from constrained_mocap_ros.camera import load_rig, write_calibration

    info = write_calibration(work / f'cam0_{n_cams}.yaml', load_rig(str(rig_path)).cameras[0])
    start('recorder', _node('recorder', [
        # log_time receive: the bag time is the arrival, so bag time - header stamp is the latency.
        f'output:={out}', "topics:=['/joint_states', '/mocap/tf', '/diagnostics', '/cam0/camera_info']",
        'log_time:=receive', *extra['recorder']]))
    initial = work / f'initial_pose_{n_cams}.yaml'
    in_process = mode == 'in_process'
    own_source = ([f"cameras:=[{', '.join(repr(n) for n in names)}]", f"sources:=[{', '.join(repr(f) for f in folders)}]",
                   f'source_rate:={float(args.fps)}'] if in_process else [])
    start('tracker', _node('tracker', [*own_source,
        f'model:={model}', f'rig:={rig_path}', 'mode:=live', "ack_topic:=''", 'marker_every:=0',
        *([f'initial_pose_file:={initial}'] if initial.is_file() else []),
        f'dry_run:={"true" if mode == "transport" else "false"}', 'diagnostics_period:=0.5',
        'wait_for_output_subscribers:=0', 'partial_timeout:=1.0', f'image_reliability:={args.qos}',
        *extra['tracker'],
    ]))
    time.sleep(4.0)  # let the tracker load the model and build its core
    if in_process:
        # The source starts reading once the core is built (its camera workers started, the
        # kernels loaded, compiled on a fresh cache): the measured time starts there.
        tracker_log = logs / f'tracker_{n_cams}_{mode}.log'
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline and procs[1].poll() is None and 'in-process source:' not in tracker_log.read_text():
            time.sleep(0.2)
        time.sleep(args.warmup + args.seconds + 2.0)
    ingest = None if in_process else start('camera_ingest', _node('camera_ingest', [
        f"cameras:=[{', '.join(repr(n) for n in names)}]", f"sources:=[{', '.join(repr(f) for f in folders)}]",
        f'rate:={float(args.fps)}', 'loop:=false', 'exit_at_eof:=false',
        f'reliable:={"true" if args.qos == "reliable" else "false"}', 'preload:=true',
        f"camera_info_urls:=[{', '.join(repr(str(info) if i == 0 else '') for i in range(n_cams))}]",
        'wait_for_subscribers:=1', 'subscriber_timeout:=60.0', *extra['camera_ingest'],
    ]))
    # The measured time starts when the ingest publishes (it waits for the tracker's subscriptions).
    ingest_log = logs / f'camera_ingest_{n_cams}_{mode}.log'
    deadline = time.monotonic() + (0.0 if in_process else 120.0)
    while time.monotonic() < deadline and ingest.poll() is None:
        if 'publishing anyway' in ingest_log.read_text() or 'on every image topic' in ingest_log.read_text():
            break
        time.sleep(0.2)
    if not in_process:
        time.sleep(args.warmup + args.seconds + 2.0)
    rss_mb = _rss_mb(procs[1].pid)
    for proc in [ingest, *procs[:2][::-1]]:
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
    ts = typestore()
    lat, recv, published = [], [], []
    last_diag: dict[str, str] = {}
    ingest_diag: dict[str, str] = {}
    with Reader(out) as reader:
        t_first = None
        for conn, t_recv, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == '/cam0/camera_info':
                published.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            elif conn.topic == '/joint_states':
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                recv.append(t_recv)
                lat.append((t_recv - stamp) / 1e6)
            elif conn.topic == '/diagnostics':
                for status in msg.status:
                    if status.name == 'tracker: pipeline':
                        last_diag = {kv.key: kv.value for kv in status.values}
                    elif status.name == 'camera_ingest':
                        ingest_diag = {kv.key: kv.value for kv in status.values}
            t_first = t_first or t_recv
    result: dict[str, Any] = {'cameras': n_cams, 'mode': mode, 'resolution': args.resolution, 'ingest_fps': args.fps,
                              'qos': args.qos}
    if recv:
        t0 = recv[0] + args.warmup * 1e9
        keep = [i for i, t in enumerate(recv) if t >= t0]
        if len(keep) >= 2:
            span = (recv[keep[-1]] - recv[keep[0]]) / 1e9
            result['rate_hz'] = round((len(keep) - 1) / span, 2) if span > 0 else 0.0
            sel = np.array([lat[i] for i in keep])
            result['latency_ms'] = {'mean': round(float(sel.mean()), 2), 'p50': round(float(np.median(sel)), 2),
                                    'p95': round(float(np.percentile(sel, 95)), 2), 'max': round(float(sel.max()), 2)}
    elif last_diag:
        rate = float(last_diag.get('rate_hz', 'nan'))
        result['rate_hz'] = round(rate, 2)
        result['latency_ms'] = {'mean': float(last_diag.get('latency_stamp_to_publish_ms_mean', 'nan'))}
    for key in ('sets_tracked', 'sets_dropped', 'sets_partial', 'sync_messages_dropped',
                'latency_stamp_to_publish_ms_mean', 'latency_receive_to_publish_ms_mean', 'rate_hz'):
        if key in last_diag:
            result.setdefault('tracker_diagnostics', {})[key] = last_diag[key]
    if ingest_diag:
        result['ingest'] = {k: ingest_diag[k] for k in ('read_ms', 'publish_ms') if k in ingest_diag}
    if in_process:  # no CameraInfo on DDS: what the tracker read itself, and what its source went past unread
        skipped = int(last_diag.get('source_sets_skipped', 0))
        result['source_sets_skipped'] = skipped
        published = [0] * (int(last_diag.get('sets_complete', 0)) + int(last_diag.get('sets_partial', 0)) + skipped)
    result['sets_published'] = len(published)
    result['sets_tracked'] = len(recv)
    result['sets_dropped'] = max(0, len(published) - len(recv))
    result['tracker_rss_mb'] = rss_mb
    # Frame k of the take is stamped base + its video time, by the ingest (its first set's stamp: the
    # earliest CameraInfo) or by the tracker's own source (which logs frame 0's stamp).
    base_ns, shift_ns = None, 0
    if in_process:  # the frames after the first one are stamped later by the wait for its result
        text = (logs / f'tracker_{n_cams}_{mode}.log').read_text()
        found = re.search(r'frame 0 stamped (\d+) ns', text)
        base_ns = int(found.group(1)) if found else None
        found = re.search(r'frames after 0 stamped (\d+) ns later', text)
        shift_ns = int(found.group(1)) if found else 0
    elif published:
        base_ns = min(published)
    if mode != 'transport' and recv:
        truth_bag = Path(args.bag) if args.bag else work / f'synth_{n_cams}'  # --bag's, else the one rendered here
        if base_ns is None:
            result['mpjpe_note'] = 'no stamp of the first frame set recorded: frames not matched'
        else:
            result.update(_live_mpjpe(out, base_ns, float(args.fps), truth_bag, shift_ns))
    return result


def _rss_mb(pid: int) -> float:
    """Resident memory (MB) of process ``pid`` and its direct children (the camera workers)."""
    pids = [pid]
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            pids.append(int(stat.parent.name))
    total = 0
    for p in pids:
        try:
            for line in Path(f'/proc/{p}/status').read_text().splitlines():
                if line.startswith('VmRSS:'):
                    total += int(line.split()[1])
        except OSError:
            continue
    return round(total / 1024, 1)


def frame_index(stamp_ns: int, base_ns: int, fps: float) -> int | None:
    """The frame a stamp of a take stamped ``base_ns`` + video time belongs to; None off the grid
    (more than 1 ms from every frame's stamp)."""
    k = round((stamp_ns - base_ns) * fps / 1e9)
    return k if k >= 0 and abs(stamp_ns - base_ns - video_time_ns(k, fps)) <= 1_000_000 else None


def _live_mpjpe(result_bag: Path, base_ns: int, fps: float, truth_bag: Path, shift_ns: int = 0) -> dict[str, Any]:
    """``mpjpe_mm`` of the recorded live poses against the bag's truth (frame k of the take = the
    truth's k-th pose) and ``mpjpe_frames``, the poses matched; a ``mpjpe_note`` when none was.
    ``shift_ns``: how much later than ``base_ns`` + video time the frames after frame 0 are stamped."""
    from constrained_mocap_ros.bag import GROUND_TRUTH_JOINT_STATES_TOPIC, GROUND_TRUTH_TF_TOPIC, BagReader
    from constrained_mocap_ros.bag.poses import read_pose_track
    from constrained_mocap_ros.eval.metrics import joint_position_errors_mm
    from constrained_mocap_ros.model.loader import load_model_text

    if not truth_bag.is_dir():
        return {'mpjpe_note': f'no ground truth: {truth_bag} is not a bag'}
    with BagReader(truth_bag) as reader:
        model = load_model_text(reader.description()[0], source=f'{truth_bag}:/mocap/model')
    truth = read_pose_track(truth_bag, model, joint_topic=GROUND_TRUTH_JOINT_STATES_TOPIC, tf_topic=GROUND_TRUTH_TF_TOPIC)
    live = read_pose_track(result_bag, model, joint_topic='/joint_states', tf_topic='/tf')
    truth_stamps = sorted(truth)
    est, ref, off_grid = [], [], 0
    for stamp, pose in live.items():
        k = 0 if stamp == base_ns else frame_index(stamp - shift_ns, base_ns, fps)
        if k is None or k >= len(truth_stamps):
            off_grid += 1
            continue
        est.append(pose)
        ref.append(truth[truth_stamps[k]])
    if not est:
        return {'mpjpe_note': f'none of {len(live)} live poses is on the frames\' stamps: frames not matched'}
    out: dict[str, Any] = {'mpjpe_mm': round(float(np.mean(joint_position_errors_mm(model, est, ref))), 2),
                           'mpjpe_frames': len(est)}
    if off_grid:
        out['mpjpe_note'] = f'{off_grid} of {len(live)} live poses not on a frame\'s stamp'
    return out


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; prints a table and writes JSON."""
    node_params(args.param)  # a bad --param fails before anything is rendered
    w, _, h = args.resolution.partition('x')
    size = (int(w), int(h))
    results = []
    if args.keep and Path(args.keep).exists():
        raise SystemExit(f'bench-nodes: --keep {args.keep} exists; give a new directory')
    with contextlib.nullcontext(args.keep) if args.keep else tempfile.TemporaryDirectory(prefix='bench_nodes_') as tmp:
        work = Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        frames = int(args.frames) or int(np.ceil(args.fps * (args.warmup + args.seconds))) + 1
        for n in args.cameras:
            rig_path, source = _frames(n, size, frames, args.bag, work, fps=args.fps)
            for mode in args.modes:
                res = _one_run(n, mode, rig_path, args, work)
                res['images'] = source
                res['params'] = list(args.param)
                results.append(res)
                print(json.dumps(res), file=sys.stderr)
    print(f'{"cams":>4} {"mode":>9} {"rate Hz":>8} {"lat p50":>8} {"p95":>7} {"dropped":>12} {"RSS MB":>7} {"MPJPE":>6}  images')
    for r in results:
        lat = r.get('latency_ms', {})
        dropped = f'{r["sets_dropped"]}/{r["sets_published"]}'
        print(f'{r["cameras"]:>4} {r["mode"]:>9} {r.get("rate_hz", float("nan")):>8} {lat.get("p50", float("nan")):>8} '
              f'{lat.get("p95", float("nan")):>7} {dropped:>12} {r["tracker_rss_mb"]:>7} {r.get("mpjpe_mm", "-")!s:>6}  {r["images"]}')
    Path(args.json_out).write_text(json.dumps({'benchmark': 'bench-nodes', 'results': results}, indent=2), encoding='utf-8')
    print(f'wrote {args.json_out}')
    return 0
