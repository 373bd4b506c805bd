"""Camera groups in worker processes: same results as in one process, and survival of a dead worker."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from constrained_mocap_ros.kinematics import Pose, exp_se3
from constrained_mocap_ros.region import Tracker, TrackerConfig
from constrained_mocap_ros.region.camera_worker import CameraWorker, CameraWorkerError, ImageSlots
from constrained_mocap_ros.region.group_calls import Prepare, Reset
from constrained_mocap_ros.region.silhouette import build_part_table

from .conftest import make_cameras, render

REPO = Path(__file__).resolve().parents[2]


def _truth(i: int) -> Pose:
    m2w = exp_se3(np.array([0, 0, 0.01 * i, 0.004 * i, 0, 0]))
    return Pose(m2w, np.array([0.3 * np.sin(0.1 * i), 0.2 * np.sin(0.07 * i), 0.4 * np.sin(0.13 * i)]))


def _frames(model, cameras, n: int, seed: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [{c.name: render(model, c, _truth(i), rng) for c in cameras} for i in range(n)]


def test_worker_processes_give_the_single_process_result(model, cameras):
    frames = _frames(model, cameras, 6, seed=11)
    results = {}
    for workers in (0, 2):
        with Tracker(model, cameras, TrackerConfig(workers=workers), _truth(0)) as tracker:
            assert len(tracker.group_cameras) == workers + 1
            assert sorted(n for g in tracker.group_cameras for n in g) == sorted(c.name for c in cameras)
            results[workers] = [tracker.process(f, i) for i, f in enumerate(frames)]
    for a, b in zip(results[0], results[2]):
        assert a.iterations == b.iterations and a.lost == b.lost
        np.testing.assert_allclose(b.pose.model2world, a.pose.model2world, atol=1e-9)
        np.testing.assert_allclose(b.joint_angles, a.joint_angles, atol=1e-9)
        assert b.n_correspondences == a.n_correspondences
        assert b.cameras_used == a.cameras_used


@pytest.mark.parametrize('threads', [2, 3, 5])
def test_threads_give_the_single_thread_result(model, threads):
    # Threads split a frame's cameras between the caller and its helpers (CameraGroup._map): the
    # same forces in the same camera order, so the same poses; 5 threads for 4 cameras: one each.
    cameras = make_cameras(n=4)
    frames = _frames(model, cameras, 5, seed=13)
    results, energies = {}, {}
    for n in (1, threads):
        with Tracker(model, cameras, TrackerConfig(threads=n), _truth(0)) as tracker:
            results[n] = [tracker.process(f, i * 10_000_000) for i, f in enumerate(frames)]
            # The region energy (the limb search's score) summed over the cameras' threads.
            energies[n] = [tracker._region_energy(_truth(k)) for k in (0, 2, 4)]
    assert energies[threads] == energies[1] and all(e != 0.0 for e in energies[1])
    for a, b in zip(results[1], results[threads]):
        assert not a.lost and a.iterations == b.iterations
        np.testing.assert_array_equal(b.pose.model2world, a.pose.model2world)
        np.testing.assert_array_equal(b.joint_angles, a.joint_angles)
        assert b.n_correspondences == a.n_correspondences and b.cameras_used == a.cameras_used


def test_threads_keep_the_camera_order_and_raise_a_camera_error(model):
    # The caller and its helper take the next camera not yet taken: a slow first camera must not
    # reorder the results, and an error in any camera's work reaches the caller after every other
    # camera's work is done (none left running into the next call).
    import threading
    import time

    from constrained_mocap_ros.region.camera_group import CameraGroup

    group = CameraGroup(make_cameras(n=4), build_part_table(model), len(model.segments),
                        TrackerConfig(threads=2).group_settings())
    try:
        seen = set()

        def work(i: int) -> int:
            seen.add(threading.get_ident())
            time.sleep(0.05 if i == 0 else 0.001)
            return 10 * i

        assert group._map(work, list(range(7))) == [0, 10, 20, 30, 40, 50, 60]
        assert len(seen) == 2  # the caller and the helper both took cameras
        done = []

        def fail(i: int) -> int:
            if i == 1:
                raise ValueError('camera 1 failed')
            time.sleep(0.01)
            done.append(i)
            return i

        with pytest.raises(ValueError, match='camera 1 failed'):
            group._map(fail, list(range(6)))
        assert sorted(done) == [0, 2, 3, 4, 5]
    finally:
        group.close()


def test_a_background_density_update_gives_the_poses_of_the_update_in_line(model, cameras):
    # The update runs while the next frame prepares; its forces wait for it. With a lost frame (a
    # black set: no update), a reset, and with a worker holding some cameras, the same poses too.
    frames = _frames(model, cameras, 8, seed=14)
    frames[4] = {name: np.zeros_like(img) for name, img in frames[4].items()}
    results = {}
    for background in (False, True):
        for workers in (0, 1):
            with Tracker(model, cameras, TrackerConfig(background_densities=background, workers=workers),
                         _truth(0)) as tracker:
                out = []
                for i, f in enumerate(frames):
                    if i == 6:
                        tracker.reset(out[-1].pose)
                    out.append(tracker.process(f, i * 10_000_000))
                results[background, workers] = out
    for workers in (0, 1):  # (a worker sums in another order than one process: 1e-14 apart)
        for a, b in zip(results[False, workers], results[True, workers]):
            assert a.lost == b.lost and a.iterations == b.iterations
            np.testing.assert_array_equal(b.pose.model2world, a.pose.model2world)
            np.testing.assert_array_equal(b.joint_angles, a.joint_angles)
    assert results[True, 0][4].lost and not results[True, 0][3].lost
    assert 'density_wait' in results[True, 0][2].timings_ms


def test_a_failed_background_density_update_is_raised_by_the_next_frame(model, cameras, monkeypatch):
    from constrained_mocap_ros.region.densities import ColourDensities

    frames = _frames(model, cameras, 4, seed=15)
    with Tracker(model, cameras, TrackerConfig(background_densities=True), _truth(0)) as tracker:
        tracker.process(frames[0], 0)
        tracker.process(frames[1], 10_000_000)
        tracker.wait_background()

        def broken(self, *args, **kwargs):
            raise MemoryError('density update failed')

        monkeypatch.setattr(ColourDensities, 'update', broken)
        tracker.process(frames[2], 20_000_000)  # returns before its update ran
        with pytest.raises(MemoryError, match='density update failed'):
            tracker.process(frames[3], 30_000_000)


def test_dead_worker_moves_its_cameras_into_the_tracker_process(model, cameras):
    frames = _frames(model, cameras, 6, seed=12)
    with Tracker(model, cameras, TrackerConfig(workers=1), _truth(0)) as tracker:
        for i in range(3):
            assert not tracker.process(frames[i], i).lost
        worker = tracker._groups[0]
        assert isinstance(worker, CameraWorker)
        os.kill(worker.process.pid, signal.SIGKILL)
        worker.process.wait(timeout=10)
        res = tracker.process(frames[3], 3)
        assert tracker.counters['worker_failures'] == 1
        assert any('camera worker' in r and 'now run in the tracker process' in r for r in res.reasons)
        assert res.cameras_used == tuple(c.name for c in cameras)
        assert len(tracker.group_cameras) == 2 and not any(isinstance(g, CameraWorker) for g in tracker._groups)
        for i in range(4, 6):
            res = tracker.process(frames[i], i)
            assert not res.lost and res.cameras_used == tuple(c.name for c in cameras)


def test_worker_error_names_the_worker_and_the_call(model, cameras):
    table = build_part_table(model)
    worker = CameraWorker(cameras[:1], table, len(model.segments), TrackerConfig().group_settings())
    try:
        worker.submit(Prepare({}, np.zeros((2, 4, 4)), 1, 1.0))  # wrong number of segments
        with pytest.raises(CameraWorkerError) as info:
            worker.result()
        assert info.value.names == (cameras[0].name,)
        assert 'prepare failed' in str(info.value) and cameras[0].name in str(info.value)
        worker.submit(Reset())  # the worker survives its call's failure
        assert worker.result() is None
    finally:
        worker.close()
    assert worker.process.poll() is not None


def test_image_slots_share_memory_between_two_mappings():
    a = ImageSlots([('cam0', 4, 5), ('cam1', 2, 3)])
    b = ImageSlots(a.layout, os.dup(a.fd))
    img = np.arange(60, dtype=np.uint8).reshape(4, 5, 3)
    assert a.write({'cam0': img}) == ('cam0',)
    np.testing.assert_array_equal(b.read(['cam0'])['cam0'], img)
    assert b.read(['cam1'])['cam1'].shape == (2, 3, 3)
    a.close()
    b.close()


def test_workers_start_from_a_script_without_a_main_guard(tmp_path):
    # multiprocessing's spawn would re-run this script in the worker and fail; our workers do not.
    # A broken constrained_mocap_ros folder in the working directory must not reach the worker.
    shadow = tmp_path / 'constrained_mocap_ros'
    shadow.mkdir()
    (shadow / '__init__.py').write_text("raise ImportError('shadow package imported')\n", encoding='utf-8')
    (tmp_path / 'scripts').mkdir()
    script = tmp_path / 'scripts' / 'no_guard.py'
    script.write_text(textwrap.dedent(f'''
        import sys
        sys.path.insert(0, {str(REPO / 'test' / 'region')!r})
        from conftest import make_cameras, make_model
        from constrained_mocap_ros.region import Tracker, TrackerConfig
        model = make_model()
        tracker = Tracker(model, make_cameras(), TrackerConfig(workers=1))
        print('groups', len(tracker.group_cameras))
        tracker.close()
    '''), encoding='utf-8')
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path, env={**os.environ, 'PYTHONPATH': str(REPO)})
    assert out.returncode == 0, out.stderr
    assert 'groups 2' in out.stdout


def test_worker_that_cannot_start_leaves_every_camera_in_the_tracker_process(model, cameras, monkeypatch):
    import constrained_mocap_ros.region.camera_worker as camera_worker

    monkeypatch.setattr(camera_worker.sys, 'executable', '/nonexistent/python3')
    frames = _frames(model, cameras, 2, seed=13)
    with Tracker(model, cameras, TrackerConfig(workers=1), _truth(0)) as tracker:
        assert tracker.group_cameras == [[c.name for c in cameras]]
        assert tracker.notes and '/nonexistent/python3' in tracker.notes[0]
        first = tracker.process(frames[0], 0)
        assert any('tracking every camera in the tracker process' in r for r in first.reasons)
        second = tracker.process(frames[1], 1)
        assert not any('tracker process' in r for r in second.reasons) and not second.lost


def test_a_failed_start_of_the_tracker_process_group_stops_the_started_workers(model, cameras, monkeypatch):
    import constrained_mocap_ros.region.tracker as region_tracker

    started: list[CameraWorker] = []

    class RecordedWorker(CameraWorker):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            started.append(self)

    def failing_group(*args, **kwargs):
        raise MemoryError('no memory for the camera group')

    monkeypatch.setattr(region_tracker, 'CameraWorker', RecordedWorker)
    monkeypatch.setattr(region_tracker, 'CameraGroup', failing_group)
    with pytest.raises(MemoryError, match='no memory for the camera group'):
        Tracker(model, cameras, TrackerConfig(workers=1), _truth(0))
    assert len(started) == 1
    assert started[0].process.poll() is not None  # the worker process is gone, not orphaned


def test_automatic_worker_count_follows_the_usable_cores(model, cameras, monkeypatch):
    monkeypatch.setattr(os, 'sched_getaffinity', lambda pid: {0, 1}, raising=False)
    with Tracker(model, cameras, TrackerConfig(workers=-1)) as tracker:
        assert len(tracker.group_cameras) == 2
    monkeypatch.setattr(os, 'sched_getaffinity', lambda pid: {0}, raising=False)
    with Tracker(model, cameras, TrackerConfig(workers=-1)) as tracker:
        assert tracker.group_cameras == [[c.name for c in cameras]]
    with Tracker(model, cameras[:1], TrackerConfig(workers=4)) as tracker:
        assert tracker.group_cameras == [[cameras[0].name]]  # one camera: nothing to split


def test_stalled_worker_times_out_and_its_cameras_move_in(model, cameras, monkeypatch):
    import constrained_mocap_ros.region.camera_worker as camera_worker

    frames = _frames(model, cameras, 3, seed=14)
    with Tracker(model, cameras, TrackerConfig(workers=1), _truth(0)) as tracker:
        tracker.process(frames[0], 0)
        worker = tracker._groups[0]
        monkeypatch.setattr(camera_worker, 'WORKER_CALL_TIMEOUT_S', 0.5)
        os.kill(worker.process.pid, signal.SIGSTOP)
        try:
            res = tracker.process(frames[1], 1)
        finally:
            if worker.process.poll() is None:
                os.kill(worker.process.pid, signal.SIGCONT)
        assert any('no answer' in r and 'now run in the tracker process' in r for r in res.reasons)
        assert tracker.counters['worker_failures'] == 1
        assert res.cameras_used == tuple(c.name for c in cameras) and not res.lost
    assert worker.process.poll() is not None  # the stalled worker was stopped, not left behind


class _FakeWorker:
    """A GroupHost standing in for a worker process: answers with its name, or fails."""

    in_process = False

    def __init__(self, name: str, fail: bool = False) -> None:
        self._names, self.fail, self.collected = [name], fail, False

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def submit(self, call) -> None:
        self.call = call

    def result(self):
        self.collected = True
        if self.fail:
            raise CameraWorkerError(f'camera worker {self._names}: {self.call.what} failed', self._names)
        return self._names[0]

    def close(self) -> None:
        pass


def test_calls_reach_every_host_and_a_failure_comes_after_all_answers(model, cameras):
    from constrained_mocap_ros.region.camera_group import CameraGroup
    from constrained_mocap_ros.region.group_calls import LocalGroup, RegionEnergy, call_all

    table = build_part_table(model)
    local = LocalGroup(CameraGroup(cameras[:1], table, len(model.segments), TrackerConfig().group_settings()))
    seg2world = model.tree.segment_transforms(_truth(0))
    hosts = [_FakeWorker('w0'), _FakeWorker('w1'), local]
    assert call_all(hosts, RegionEnergy(seg2world)) == ['w0', 'w1', 0.0]  # no view yet: energy 0
    failing = [_FakeWorker('w0', fail=True), _FakeWorker('w1'), local]
    with pytest.raises(CameraWorkerError, match='region_energy failed') as info:
        call_all(failing, RegionEnergy(seg2world))
    assert info.value.names == ('w0',) and failing[1].collected
