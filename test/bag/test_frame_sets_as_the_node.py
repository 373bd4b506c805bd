"""Offline frame sets (``BagReader.iter_frame_sets``, what ``track`` uses) equal the tracker node's.

The node feeds each image to :class:`~constrained_mocap_ros.sync.FrameGrouper` as it arrives,
with the receive time as the clock, and polls it on a timer every quarter of
``partial_timeout``; the offline path reads a bag whose log times are those receive times.
Same messages, same sets: jittered stamps, dropped images, images received out of order and
a camera outage longer than the partial timeout.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from constrained_mocap_ros.bag import BagWriter, iter_frame_sets
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.sync import DEFAULT_PARTIAL_TIMEOUT_S, DEFAULT_QUEUE_SIZE, DEFAULT_SLOP_S, FrameGrouper

PERIOD_NS = 33_333_333  # 30 fps
T0 = 1_700_000_000_000_000_000
FRAMES = 40
SLOP_NS = round(DEFAULT_SLOP_S * 1e9)
TIMEOUT_NS = round(DEFAULT_PARTIAL_TIMEOUT_S * 1e9)


def _arrivals(rig) -> list[tuple[int, str, int, int]]:
    """``(receive time, camera, stamp, image id)`` in receive order: a software-synchronised, lossy rig."""
    rng = np.random.default_rng(12)
    out = []
    for k in range(FRAMES):
        for c, cam in enumerate(rig.names):
            if rng.random() < 0.1 or (cam == 'cam3' and 20 <= k < 32):  # dropped; cam3 out for 0.4 s
                continue
            stamp = T0 + k * PERIOD_NS + int(np.clip(rng.normal(0, 2e6), -3e6, 3e6))
            delay = int(rng.uniform(0, 8e6))
            if rng.random() < 0.05:
                delay += 45_000_000  # received after this camera's next image: out of order
            out.append((stamp + delay, cam, stamp, (k * len(rig.names) + c) % 256))
    return sorted(out)


def _node_sets(rig, arrivals, timeout_ns: int | None = TIMEOUT_NS) -> tuple[list[tuple[dict, tuple, dict]], FrameGrouper]:
    """What the tracker node (default parameters; ``partial_timeout: 0`` for None) makes of these arrivals, without rclpy."""
    grouper = FrameGrouper(rig.names, slop_ns=SLOP_NS, queue_size=DEFAULT_QUEUE_SIZE, partial_timeout_ns=timeout_ns)
    tick = TIMEOUT_NS // 4
    next_tick = arrivals[0][0] + tick
    sets = []
    for now, cam, stamp, image_id in arrivals:
        while next_tick <= now:  # the node's partial-set timer
            sets += grouper.poll(next_tick)
            next_tick += tick
        sets += grouper.add(cam, stamp, image_id, now_ns=now)[1]
    end = arrivals[-1][0] + TIMEOUT_NS + tick
    while next_tick <= end:
        sets += grouper.poll(next_tick)
        next_tick += tick
    return [(fs.stamps, fs.missing, fs.messages) for fs in sets], grouper


def test_offline_frame_sets_are_the_nodes_for_jittered_lossy_reordered_images(tmp_path: Path) -> None:
    rig = load_rig('lab4').scaled_to(16, 12)
    arrivals = _arrivals(rig)
    path = tmp_path / 'bag'
    with BagWriter(path) as bag:
        bag.write_description(T0, rig_yaml=rig.to_yaml())
        for now, cam, stamp, image_id in arrivals:
            image = np.full((12, 16, 3), image_id, np.uint8)
            bag.write_camera_frame(rig.camera(cam), image, stamp, log_ns=now)

    node, grouper = _node_sets(rig, arrivals)
    offline = [
        (fs.stamps, fs.missing, {cam: int(image[0, 0, 0]) for cam, image in fs.messages.items()})
        for fs in iter_frame_sets(path, complete_only=False, slop_ns=SLOP_NS)
    ]
    assert offline == node
    # The input really has all the cases: partial sets from drops, from the outage's timeouts,
    # sets split by jitter beyond the slop, and images dropped for arriving out of order.
    missing = [m for _, m, _ in node if m]
    assert sum(m == ('cam3',) for m in missing) >= 8 and len(missing) < len(node)
    assert sum(grouper.late.values()) >= 2
    assert FRAMES - 5 <= len(node) <= FRAMES + 10
    stamps = [max(s.values()) for s, _, _ in node]
    assert stamps == sorted(stamps)  # sets never go back in time

    # Complete sets only: the node with partial_timeout 0 (plain message_filters).
    node_complete, _ = _node_sets(rig, arrivals, None)
    complete = [
        (fs.stamps, fs.missing, {cam: int(image[0, 0, 0]) for cam, image in fs.messages.items()})
        for fs in iter_frame_sets(path, slop_ns=SLOP_NS)
    ]
    assert complete == node_complete and len(complete) >= FRAMES // 3
    assert all(not m for _, m, _ in complete)
