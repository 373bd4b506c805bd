"""Fault injection, offline ``track`` counts what the node counts (issue 17).

Out-of-order and duplicate stamps, an unsupported encoding and a corrupt JPEG are skipped and
counted (the node's kinds), not a silent drop or an aborted run; a failed run leaves no partial
result bag behind, so the rerun with the same ``--out`` works.
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.bag import BagReader, BagWriter, compressed_image_to_msg, image_to_msg
from constrained_mocap_ros.bag.topics import DIAGNOSTICS_TOPIC
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.eval import read_diagnostics
from constrained_mocap_ros.model import load_model
from constrained_mocap_ros.tools import track

T0 = 1_700_000_000_000_000_000
PERIOD = 40_000_000
N_SETS = 5


def _write_faulty_bag(path: Path) -> None:
    """cam0: a duplicate stamp and an out-of-order stamp; cam1: JPEG with one corrupt image;
    cam2: one image in an unsupported encoding; cam3: clean."""
    rig = load_rig('lab4').scaled_to(80, 60)
    rng = np.random.default_rng(17)
    with BagWriter(path) as writer:
        writer.write_description(T0 - 1, model_yaml=load_model('cyclist').yaml_text, rig_yaml=rig.to_yaml())
        for k in range(N_SETS):
            stamp = T0 + k * PERIOD
            for cam in rig.cameras:
                image = rng.integers(0, 256, (cam.height, cam.width, 3), dtype=np.uint8)
                frame = cam.frame_id or f'{cam.name}_optical'
                if cam.name == 'cam1':
                    msg = compressed_image_to_msg(image, stamp, frame)
                    if k == 2:
                        msg = dataclasses.replace(msg, data=np.frombuffer(b'\xff\xd8 not a jpeg', np.uint8))
                    writer.write('/cam1/image_raw/compressed', msg, stamp)
                    continue
                msg = image_to_msg(image, stamp, frame)
                if cam.name == 'cam2' and k == 3:
                    msg = dataclasses.replace(msg, encoding='rgb16')
                writer.write(f'/{cam.name}/image_raw', msg, stamp)
                if cam.name == 'cam0' and k == 1:
                    writer.write('/cam0/image_raw', image_to_msg(image, stamp, frame), stamp + 1)  # duplicate stamp
                if cam.name == 'cam0' and k == 3:
                    writer.write('/cam0/image_raw', image_to_msg(image, stamp - 3 * PERIOD, frame), stamp + 1)


def _args(bag: Path, out: Path) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    track.add_parser(parser.add_subparsers())
    return parser.parse_args(['track', str(bag), '--out', str(out), '--no-progress', '--no-truth-init',
                              '--set', 'iterations=2', '--set', 'min_iterations=1',
                              # bad images are skipped before any camera group sees them: one process
                              '--set', 'workers=0'])


def test_bad_images_are_skipped_and_counted_as_the_node_counts_in_the_summary_and_per_frame(tmp_path: Path) -> None:
    bag = tmp_path / 'faulty'
    _write_faulty_bag(bag)
    with BagReader(bag) as reader:
        skipped: dict[str, dict[str, int]] = {}
        sets = list(reader.iter_frame_sets(complete_only=False, skipped=skipped))
    assert skipped == {'cam0': {'out_of_order': 2}, 'cam1': {'undecodable': 1}, 'cam2': {'encoding': 1}}
    assert len(sets) == N_SETS  # no set silently lost
    assert 'cam1' not in sets[2].messages and 'cam2' not in sets[3].messages
    out = tmp_path / 'out'
    summary = track.track_bag(_args(bag, out))
    assert summary['frames'] == N_SETS
    assert summary['skipped_images'] == {'out_of_order': 2, 'encoding': 1, 'undecodable': 1}
    assert summary['skipped_images_by_camera'] == skipped
    # ... and in the per-frame /mocap/diagnostics records (what eval and users read per frame).
    records = read_diagnostics(out, DIAGNOSTICS_TOPIC)
    frames = [records[T0 + k * PERIOD] for k in range(N_SETS)]
    # The undecodable and wrong-encoding images in the record of their own set, with a reason.
    assert frames[2]['skipped_images']['cam1'] == {'undecodable': 1}
    assert 'cam1: 1 image skipped (undecodable)' in frames[2]['reasons']
    assert frames[3]['skipped_images']['cam2'] == {'encoding': 1}
    assert 'cam2: 1 image skipped (encoding)' in frames[3]['reasons']
    # cam0's duplicate (after set 1) and its stale re-send (after set 3) arrive once their set is
    # complete: each is in the next set's record, as the node reports an image arriving between sets.
    assert [f['skipped_images'].get('cam0', {}).get('out_of_order', 0) for f in frames] == [0, 0, 1, 0, 1]
    assert frames[0]['skipped_images'] == frames[1]['skipped_images'] == {}
    assert not any('skipped' in r for r in frames[1]['reasons'])


def test_a_failed_run_leaves_no_partial_output(tmp_path: Path, monkeypatch) -> None:
    from constrained_mocap_ros.region import Tracker

    bag = tmp_path / 'faulty'
    _write_faulty_bag(bag)
    out = tmp_path / 'out'
    original = Tracker.process
    calls = []

    def failing(self, frame, stamp_ns):
        calls.append(stamp_ns)
        if len(calls) == 3:
            raise MemoryError('injected')
        return original(self, frame, stamp_ns)

    monkeypatch.setattr(Tracker, 'process', failing)
    with pytest.raises(MemoryError, match='injected'):
        track.track_bag(_args(bag, out))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['faulty']  # nothing at --out, no temporary left
    monkeypatch.setattr(Tracker, 'process', original)
    summary = track.track_bag(_args(bag, out))
    assert summary['frames'] == N_SETS
    with BagReader(out) as reader:
        assert reader.message_counts()['/joint_states'] == N_SETS
