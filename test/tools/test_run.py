"""``constrained-mocap run``: the tracker's parameters follow the bag's image transport."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.bag import BagWriter, compressed_image_to_msg, image_to_msg
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.tools import run as run_tool
from constrained_mocap_ros.tools.run import RunError, bag_images_compressed, tracker_parameters

T0 = 1_000_000_000


def write_bag(path: Path, transports: dict[str, tuple[str, ...]], *, rig: bool = True) -> Path:
    """One frame per camera; ``transports``: camera -> ('raw',), ('jpeg',) or both."""
    rng = np.random.default_rng(9)
    image = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
    lab4 = load_rig('lab4')
    with BagWriter(path) as writer:
        if rig:
            writer.write_description(T0 - 1, rig_yaml=lab4.to_yaml())
        for cam, kinds in transports.items():
            if 'raw' in kinds:
                writer.write(f'/{cam}/image_raw', image_to_msg(image, T0, f'{cam}_optical'), T0)
            if 'jpeg' in kinds:
                writer.write(f'/{cam}/image_raw/compressed', compressed_image_to_msg(image, T0, f'{cam}_optical'), T0)
    return path


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    run_tool.add_parser(parser.add_subparsers())
    return parser.parse_args(['run', *argv])


CAMS = ('cam0', 'cam1', 'cam2', 'cam3')


def test_jpeg_bags_make_the_tracker_subscribe_to_compressed_images(tmp_path: Path):
    jpeg = write_bag(tmp_path / 'jpeg', {c: ('jpeg',) for c in CAMS})
    raw = write_bag(tmp_path / 'raw', {c: ('raw',) for c in CAMS})
    both = write_bag(tmp_path / 'both', {c: ('raw', 'jpeg') for c in CAMS})
    no_rig = write_bag(tmp_path / 'no_rig', {'left': ('jpeg',), 'right': ('jpeg',)}, rig=False)
    # A rig camera the bag has no images of does not count (the tracker is told which it has).
    partial_rig = write_bag(tmp_path / 'partial', {'cam0': ('jpeg',), 'cam2': ('jpeg',)})
    assert bag_images_compressed(jpeg) and bag_images_compressed(no_rig) and bag_images_compressed(partial_rig)
    assert not bag_images_compressed(raw)
    assert not bag_images_compressed(both)  # raw wins, as in the offline track

    params = tracker_parameters(parse('--bag', str(jpeg), '--record', str(tmp_path / 'out')))
    assert 'compressed:=true' in params and f'description_bag:={jpeg}' in params
    assert 'compressed:=true' not in tracker_parameters(parse('--bag', str(raw)))
    # --set comes last, so the caller can still override the detection.
    params = tracker_parameters(parse('--bag', str(jpeg), '--set', 'compressed:=false'))
    assert params.index('compressed:=false') > params.index('compressed:=true')
    # Live sources: no bag to look at.
    assert not any(p.startswith('compressed') for p in tracker_parameters(parse('--source', 'cam0=0')))


def test_source_scale_is_checked_against_the_in_process_sources_of_the_command_line():
    """``--set source_scale=...`` scales the frames the tracker reads itself: accepted with
    ``--in-process``; without it (images from camera_ingest's topics) refused before any node starts."""
    from constrained_mocap_ros.pipeline.errors import PipelineError

    params = tracker_parameters(parse('--in-process', '--source', 'cam0=a.mp4', '--set', 'source_scale=0.125'))
    assert 'source_scale:=0.125' in params
    with pytest.raises(PipelineError, match='source_scale 0.125 needs the in-process source'):
        tracker_parameters(parse('--source', 'cam0=a.mp4', '--set', 'source_scale=0.125'))


def test_a_bag_mixing_raw_only_and_jpeg_only_cameras_is_refused_before_any_node_starts(tmp_path: Path, monkeypatch):
    mixed = write_bag(tmp_path / 'mixed', {'cam0': ('raw',), 'cam1': ('jpeg',), 'cam2': ('raw', 'jpeg'), 'cam3': ('raw',)})
    with pytest.raises(RunError, match=r"\['cam0', 'cam3'\] have only raw .*\['cam1'\] only JPEG"):
        bag_images_compressed(mixed)
    started = []
    monkeypatch.setattr(run_tool._Pipeline, 'start', lambda self, name, cmd: started.append(name))
    with pytest.raises(RunError, match='one image transport'):
        run_tool.run(parse('--bag', str(mixed), '--record', str(tmp_path / 'out')))
    assert started == []


def test_the_nodes_get_a_fastdds_profile_with_a_short_heartbeat_unless_the_caller_has_one(tmp_path: Path,
                                                                                          monkeypatch):
    import xml.etree.ElementTree as ET

    monkeypatch.setattr(run_tool.tempfile, 'gettempdir', lambda: str(tmp_path))
    base = {'ROS_DOMAIN_ID': '17'}
    env = run_tool.node_environment(base)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and env['ROS_DOMAIN_ID'] == '17'
    profile = Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert profile.parent == tmp_path and profile.read_text(encoding='utf-8') == run_tool.FASTDDS_PROFILE
    root = ET.fromstring(run_tool.FASTDDS_PROFILE.encode())
    ns = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'
    # Only the writers' timing: no transport, participant or discovery settings that could move DDS off loopback.
    assert [child.tag for child in root] == [f'{ns}data_writer']
    period = root.find(f'{ns}data_writer/{ns}times/{ns}heartbeatPeriod')
    assert int(period.find(f'{ns}sec').text) + int(period.find(f'{ns}nanosec').text) * 1e-9 == pytest.approx(0.1)
    assert base == {'ROS_DOMAIN_ID': '17'}  # the caller's mapping is not modified
    # Each call writes its own private file (no fixed name another user could plant in /tmp).
    other = Path(run_tool.node_environment(base)['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert other != profile and other.read_text(encoding='utf-8') == run_tool.FASTDDS_PROFILE
    assert profile.stat().st_mode & 0o077 == 0
    # The caller's own profile, or another RMW, is left alone.
    for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
        env = run_tool.node_environment({**base, name: '/etc/mine.xml'})
        assert env[name] == '/etc/mine.xml' and len([k for k in env if k.endswith('_DEFAULT_PROFILES_FILE')]) == 1
    assert 'FASTRTPS_DEFAULT_PROFILES_FILE' not in run_tool.node_environment({**base, 'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'})
    assert run_tool.node_environment({'ROS_DOMAIN_ID': ''})['ROS_DOMAIN_ID'] != ''


def test_the_player_groups_frame_sets_with_the_trackers_slop(tmp_path: Path, repo_root: Path):
    shipped = [str(repo_root / 'config' / 'tracker.yaml'), str(repo_root / 'config' / 'tracker_node.yaml')]
    assert run_tool.tracker_slop_s(shipped, []) == pytest.approx(0.005)
    mine = tmp_path / 'mine.yaml'
    mine.write_text('/**:\n  ros__parameters:\n    slop: 0.012\n', encoding='utf-8')
    assert run_tool.tracker_slop_s([*shipped, str(mine)], []) == pytest.approx(0.012)
    assert run_tool.tracker_slop_s([*shipped, str(mine)], ['slop:=0.02', 'iterations:=4']) == pytest.approx(0.02)
    assert run_tool.tracker_slop_s([str(tmp_path / 'absent.yaml')], ['slop:=fast']) == run_tool.DEFAULT_TRACKER_SLOP_S


def test_nodes_do_not_import_a_constrained_mocap_ros_folder_in_the_working_directory(tmp_path: Path, ros_env):
    import subprocess

    import constrained_mocap_ros

    decoy = tmp_path / 'constrained_mocap_ros'
    decoy.mkdir()
    (decoy / '__init__.py').write_text("raise SystemExit('decoy package imported')\n", encoding='utf-8')
    cmd = run_tool.node_command('recorder', ['output:=x'])
    assert cmd[cmd.index('-m') + 1] == 'constrained_mocap_ros.nodes.recorder'
    probe = [*cmd[:cmd.index('-m')], '-c', 'import constrained_mocap_ros; print(constrained_mocap_ros.__file__)']
    done = subprocess.run(probe, cwd=tmp_path, env=ros_env, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()) == Path(constrained_mocap_ros.__file__)
