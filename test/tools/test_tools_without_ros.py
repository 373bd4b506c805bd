"""The commands run on a machine without ROS 2: ``run --write-params`` and ``track`` never import rclpy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from ros_block import BLOCK_ROS

from constrained_mocap_ros.bag import BagWriter
from constrained_mocap_ros.camera import load_rig
from constrained_mocap_ros.model.loader import load_model
from constrained_mocap_ros.pipeline import default_parameter_files

PROBE = BLOCK_ROS + r'''
import json
import sys

from constrained_mocap_ros import cli

status = cli.main(sys.argv[1:])
ros_loaded = sorted(m for m in sys.modules if m.partition('.')[0] in blocked)
print(json.dumps({'blocker_works': blocker_works, 'status': status, 'ros_loaded': ros_loaded}), file=sys.stderr)
'''


def _probe(run_python, *argv: str) -> dict:
    done = run_python(['-c', PROBE, *argv], timeout=300)
    report = json.loads(done.stderr.strip().splitlines()[-1])
    assert report['blocker_works'] is True
    assert report['ros_loaded'] == [], report
    assert report['status'] in (0, None), done.stdout + done.stderr
    return report


def test_write_params_runs_without_ros(run_python, tmp_path: Path) -> None:
    _probe(run_python, 'run', '--write-params', str(tmp_path))
    for name, text in default_parameter_files().items():
        assert (tmp_path / name).read_text(encoding='utf-8') == text


def test_track_runs_without_ros(run_python, tmp_path: Path) -> None:
    bag = tmp_path / 'noise'
    rig = load_rig('lab4').scaled_to(40, 30)
    rng = np.random.default_rng(3)
    with BagWriter(bag) as writer:
        writer.write_description(1_000, model_yaml=load_model('cyclist').yaml_text, rig_yaml=rig.to_yaml())
        for k in range(2):
            for camera in rig.cameras:
                image = rng.integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)
                writer.write_camera_frame(camera, image, 1_000 + k * 10_000_000)
    out = tmp_path / 'out'
    _probe(run_python, 'track', str(bag), '--out', str(out), '--no-progress', '--set', 'iterations=1',
           '--set', 'min_iterations=1', '--set', 'workers=0', '--marker-every', '1')
    assert out.is_dir()
