"""synthesize(): the bag's topics, counts, sizes, ground truth, determinism, drops; the CLI."""
from __future__ import annotations

import numpy as np
import pytest

from constrained_mocap_ros.bag.messages import joint_state_from_msg, rgb_from_msg, tf_message_to_transforms
from constrained_mocap_ros.bag.reader import BagReader
from constrained_mocap_ros.cli import main
from constrained_mocap_ros.model import load_model_text
from constrained_mocap_ros.synth.errors import SynthError
from constrained_mocap_ros.synth.scene import synthesize

W, H = 48, 36


def _raw(path):
    with BagReader(path) as bag:
        return [(m.topic, m.stamp_ns, m.data) for m in bag.raw_messages()]


def test_cyclist_bag_reads_back_with_ground_truth(tmp_path):
    out = tmp_path / 'cyc'
    res = synthesize('cyclist', 'lab4', 3, (W, H), out, seed=1)
    assert res.images == 12 and res.max_constraint_violation_m < 1e-4
    with BagReader(out) as bag:
        topics = bag.topics
        counts = bag.message_counts()
        cams = [f'cam{i}' for i in range(4)]
        for cam in cams:
            assert topics[f'/{cam}/image_raw'] == 'sensor_msgs/msg/Image'
            assert counts[f'/{cam}/image_raw'] == 3 and counts[f'/{cam}/camera_info'] == 3
        assert counts['/ground_truth/joint_states'] == 3 and counts['/ground_truth/tf'] == 3
        assert topics['/ground_truth/tf'] == 'tf2_msgs/msg/TFMessage'
        model_yaml, rig_yaml = bag.description()
        model = load_model_text(model_yaml)
        images = [m for m in bag.messages(['/cam0/image_raw'])]
        img = rgb_from_msg(images[0].msg)
        assert img.shape == (H, W, 3) and img.dtype == np.uint8
        js = [joint_state_from_msg(m.msg) for m in bag.messages(['/ground_truth/joint_states'])]
        assert tuple(js[0].names) == model.joint_names
        stamps = [j.stamp_ns for j in js]
        assert stamps == [1_000_000_000, 1_010_000_000, 1_020_000_000]
        tf = [tf_message_to_transforms(m.msg) for m in bag.messages(['/ground_truth/tf'])]
        assert {t.child for t in tf[0]} == set(model.tree.segment_names)
        assert all(t.parent == 'world' for t in tf[0])
        # Image stamps equal the frame-set stamps on every camera (hardware trigger).
        for cam in cams:
            got = [m.msg.header.stamp.nanosec + m.msg.header.stamp.sec * 10**9
                   for m in bag.messages([f'/{cam}/image_raw'])]
            assert got == stamps
        assert 'lab4' in rig_yaml
    # The ground truth in the bag satisfies the constraints.
    from constrained_mocap_ros.kinematics import Pose
    tree = model.tree
    for j, t in zip(js, tf):
        frames = {x.child: x.child2parent for x in t}
        root = frames[tree.segment_names[0]].copy()
        root[:3, 3] -= root[:3, :3] @ tree.origins[0]
        d = model.constraint_distances(Pose(root, np.asarray(j.position)))
        assert max(v.max() for v in d.values()) < 1e-4


def test_same_seed_same_bytes_other_seed_differs(tmp_path):
    a = synthesize('snowboard', 'outdoor7', 2, (W, H), tmp_path / 'a', seed=3, compressed=True)
    b = synthesize('snowboard', 'outdoor7', 2, (W, H), tmp_path / 'b', seed=3, compressed=True)
    c = synthesize('snowboard', 'outdoor7', 2, (W, H), tmp_path / 'c', seed=4, compressed=True)
    ra, rb, rc = _raw(a.path), _raw(b.path), _raw(c.path)
    assert ra == rb
    assert [m[2] for m in ra if 'image' in m[0]] != [m[2] for m in rc if 'image' in m[0]]
    with BagReader(a.path) as bag:
        assert bag.topics['/cam6/image_raw/compressed'] == 'sensor_msgs/msg/CompressedImage'
        msg = next(iter(bag.messages(['/cam3/image_raw/compressed']))).msg
        assert rgb_from_msg(msg).shape == (H, W, 3)


def test_drop_rate_and_jitter_on_sqlite3(tmp_path):
    res = synthesize('snowboard', 'outdoor7', 6, (W, H), tmp_path / 'd', seed=0, drop_rate=0.3, jitter_ms=2.0,
                     storage='sqlite3', motion_blur=1)
    assert res.images < 6 * 7
    with BagReader(res.path) as bag:
        counts = bag.message_counts()
        n_img = sum(v for k, v in counts.items() if k.endswith('/image_raw'))
        assert n_img == res.images
        assert counts['/ground_truth/joint_states'] == 6  # ground truth is never dropped
        stamps = {}
        for m in bag.messages([t for t in bag.topics if t.endswith('/image_raw')]):
            stamps.setdefault(m.topic, []).append(m.msg.header.stamp.sec * 10**9 + m.msg.header.stamp.nanosec)
    flat = sorted(s for v in stamps.values() for s in v)
    assert any(s % 10_000_000 for s in flat)  # jittered off the 10 ms grid
    assert list((tmp_path / 'd').glob('*.db3'))


def test_rendered_silhouette_is_inside_the_image(tmp_path):
    from constrained_mocap_ros.camera import load_rig
    from constrained_mocap_ros.synth.motions import make_motion
    from constrained_mocap_ros.synth.scene import SCENES, build_views

    motion = make_motion('cyclist', frames=1)
    rig = load_rig('lab4').scaled_to(80, 60)
    for view in build_views(motion.model, rig, SCENES['cyclist']):
        posed = [motion.meshes.posed(motion.model.tree.segment_transforms(motion.poses[0]))]
        _, sil = view.radiance(posed, 0.0)
        assert 0.01 < sil.mean() < 0.5
        rows, cols = np.nonzero(sil)
        assert rows.min() > 0 and cols.min() > 0 and rows.max() < 59 and cols.max() < 79


def test_bad_options_raise(tmp_path):
    with pytest.raises(SynthError, match='scene'):
        synthesize('rowing', None, 1, (W, H), tmp_path / 'x')
    (tmp_path / 'exists').mkdir()
    with pytest.raises(SynthError, match='exists'):
        synthesize('cyclist', None, 1, (W, H), tmp_path / 'exists')


def test_cli_writes_a_bag(tmp_path, capsys):
    out = tmp_path / 'cli'
    rc = main(['synth', '--scene', 'cyclist', '--cadence-rpm', '90', '--frames', '2', '--resolution', f'{W}x{H}', '--out', str(out),
               '--compressed', '--json'])
    assert rc == 0
    text = capsys.readouterr().out
    assert '"frames_per_s"' in text and '"images": 8' in text
    assert main(['synth', '--out', str(out), '--frames', '1']) == 1  # exists -> error, exit 1


def test_mcap_bag_reads_with_the_mcap_package(tmp_path):
    from mcap.reader import make_reader

    res = synthesize('cyclist', 'lab4', 2, (W, H), tmp_path / 'm', seed=0)
    files = list(res.path.glob('*.mcap'))
    assert len(files) == 1
    with files[0].open('rb') as f:
        counts: dict[str, int] = {}
        for _schema, channel, _message in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts['/cam2/image_raw'] == 2 and counts['/ground_truth/tf'] == 2 and counts['/mocap/model'] == 1
