"""synth --perturb: the light step, the image noise and the missing camera do what the help says."""
from __future__ import annotations

import json

import numpy as np
import pytest

from constrained_mocap_ros.bag.messages import rgb_from_msg
from constrained_mocap_ros.bag.reader import BagReader
from constrained_mocap_ros.cli import main
from constrained_mocap_ros.synth.errors import SynthError
from constrained_mocap_ros.synth.perturb import NOISE_SIGMA, make_perturbation, parse_perturbation
from constrained_mocap_ros.synth.render import GAMMA
from constrained_mocap_ros.synth.scene import synthesize

W, H = 64, 48


def _images(path, camera):
    """Camera ``camera``'s images of the bag, by frame-set stamp."""
    with BagReader(path) as bag:
        return {m.stamp_ns: rgb_from_msg(m.msg).astype(np.float64) for m in bag.messages([f'/{camera}/image_raw'])}


def test_perturbation_names_parse_combine_and_are_seeded():
    assert parse_perturbation('none') == ()
    assert parse_perturbation('light+noise') == ('light', 'noise')
    with pytest.raises(SynthError, match='unknown.*fog.*light, noise, missing-camera'):
        parse_perturbation('fog')
    a = make_perturbation('light+missing-camera', 7, 100, seed=3)
    assert a == make_perturbation('light+missing-camera', 7, 100, seed=3)
    assert 25 <= a.light_from_frame < 50 and a.missing_frames == (25, 75)
    assert all(0.35 <= g <= 0.65 for g in a.light_gain) and len(a.light_tint) == 7
    # Each name's details are drawn the same whether or not another name is combined with it.
    assert make_perturbation('light', 7, 100, seed=3).light_gain == a.light_gain
    assert make_perturbation('missing-camera', 7, 100, seed=3).missing_camera == a.missing_camera
    others = {make_perturbation('missing-camera', 7, 100, seed=s).missing_camera for s in range(12)}
    assert len(others) > 1  # the seed picks the camera
    assert make_perturbation('missing-camera-all', 4, 10, seed=0).missing_frames == (0, 10)
    assert not make_perturbation('none', 4, 10).active


def test_missing_camera_delivers_no_images_over_its_span(tmp_path):
    frames = 8
    res = synthesize('cyclist', 'lab4', frames, (W, H), tmp_path / 'bag', seed=2, perturb='missing-camera', perturb_seed=5)
    p = make_perturbation('missing-camera', 4, frames, seed=5)
    gone = f'cam{p.missing_camera}'
    assert res.perturbation['missing_camera'] == {'camera': gone, 'frames': [2, 5]}
    assert res.images == 4 * frames - 4
    with BagReader(tmp_path / 'bag') as bag:
        counts = bag.message_counts()
        stamps = sorted(m.stamp_ns for m in bag.messages(['/ground_truth/joint_states']))
    for cam in (f'cam{i}' for i in range(4)):
        assert counts[f'/{cam}/image_raw'] == (frames - 4 if cam == gone else frames)
    assert sorted(_images(tmp_path / 'bag', gone)) == stamps[:2] + stamps[6:]


def test_none_is_the_unperturbed_take_and_noise_adds_the_stated_sigma(tmp_path):
    clean = synthesize('cyclist', 'lab4', 2, (W, H), tmp_path / 'clean', seed=4, noise_sigma=0.0)
    synthesize('cyclist', 'lab4', 2, (W, H), tmp_path / 'none', seed=4, noise_sigma=0.0, perturb='none')
    noisy = synthesize('cyclist', 'lab4', 2, (W, H), tmp_path / 'noisy', seed=4, noise_sigma=0.0, perturb='noise')
    assert clean.perturbation == {'name': 'none', 'seed': 4}
    assert noisy.perturbation['noise_sigma'] == NOISE_SIGMA
    diffs = []
    for cam in ('cam0', 'cam2'):
        a, b, n = (_images(tmp_path / name, cam) for name in ('clean', 'none', 'noisy'))
        for stamp in a:
            assert np.array_equal(a[stamp], b[stamp])
            inside = (a[stamp] > 40) & (a[stamp] < 215)  # no clipping at 0 / 255
            diffs.append((n[stamp] - a[stamp])[inside])
    d = np.concatenate(diffs)
    assert abs(d.mean()) < 0.5
    assert d.std() == pytest.approx(NOISE_SIGMA, rel=0.08)


def test_light_step_scales_each_camera_by_its_gain_and_tint_from_its_frame(tmp_path):
    frames = 8
    p = make_perturbation('light', 4, frames, seed=9)
    clean = tmp_path / 'clean'
    synthesize('cyclist', 'lab4', frames, (W, H), clean, seed=1, noise_sigma=0.0)
    synthesize('cyclist', 'lab4', frames, (W, H), tmp_path / 'light', seed=1, noise_sigma=0.0, perturb='light',
               perturb_seed=9)
    for v in (0, 3):
        a, b = _images(clean, f'cam{v}'), _images(tmp_path / 'light', f'cam{v}')
        stamps = sorted(a)
        for k, stamp in enumerate(stamps):
            if k < p.light_from_frame:
                assert np.array_equal(a[stamp], b[stamp])
                continue
            ok = ((a[stamp] > 30) & (a[stamp] < 250) & (b[stamp] > 30)).all(axis=2)
            lin_a = (a[stamp][ok] / 255.0) ** GAMMA
            lin_b = (b[stamp][ok] / 255.0) ** GAMMA
            ratio = lin_b.sum(axis=0) / lin_a.sum(axis=0)
            expected = p.light_gain[v] * np.asarray(p.light_tint[v])
            assert ratio == pytest.approx(expected, rel=0.05)


def test_synth_cli_perturb_lists_what_it_did(tmp_path, capsys):
    out = tmp_path / 'bag'
    assert main(['synth', '--scene', 'cyclist', '--frames', '4', '--resolution', f'{W}x{H}', '--out', str(out),
                 '--perturb', 'light+missing-camera-all', '--perturb-seed', '1', '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    gone = summary['perturbation']['missing_camera']
    assert gone['frames'] == [0, 3] and summary['images'] == 12
    assert set(summary['perturbation']['light']['gain']) == {'cam0', 'cam1', 'cam2', 'cam3'}
    with BagReader(out) as bag:
        assert bag.message_counts().get(f"/{gone['camera']}/image_raw", 0) == 0
    assert main(['synth', '--frames', '2', '--resolution', f'{W}x{H}', '--out', str(tmp_path / 'b2'),
                 '--perturb', 'fog']) != 0
    assert 'fog' in capsys.readouterr().err
