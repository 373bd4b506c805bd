"""The tracker's in-process source: image folders read in lockstep, stamped by video time, as RGB."""
from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from constrained_mocap_ros.pipeline.video_source import InProcessSource
from constrained_mocap_ros.video import VideoError


def _folders(tmp_path, n_frames: int = 3, size=(32, 24)):
    folders = []
    for cam in range(2):
        folder = tmp_path / f'cam{cam}'
        folder.mkdir()
        for k in range(n_frames):
            rgb = np.zeros((size[1], size[0], 3), np.uint8)
            rgb[..., 0] = 10 * k + cam  # red encodes frame and camera
            rgb[..., 2] = 200
            cv2.imwrite(str(folder / f'{k:03d}.png'), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        folders.append(str(folder))
    return folders


def test_sets_are_read_in_lockstep_as_rgb_and_stamped_by_video_time(tmp_path):
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path), sizes=[(32, 24), (32, 24)], fps=50.0)
    got = []
    try:
        sets = source.run(lambda item, images: got.append((item, images)), threading.Event(), pace=False)
    finally:
        source.close()
    assert sets == 3 and [item.index for item, _ in got] == [0, 1, 2]
    assert all(item.complete and not item.missing for item, _ in got)
    stamps = [item.stamp_ns for item, _ in got]
    assert np.diff(stamps).tolist() == [20_000_000, 20_000_000]  # 50 Hz video time, not the wall clock
    for k, (_, images) in enumerate(got):
        assert sorted(images) == ['cam0', 'cam1']
        assert images['cam1'].shape == (24, 32, 3) and images['cam1'].dtype == np.uint8
        assert images['cam1'][0, 0].tolist() == [10 * k + 1, 0, 200]  # RGB, cam1's frame k


def test_frames_are_checked_at_the_calibrated_size_and_tracked_resized(tmp_path):
    """``source_scale``: the frame must have the calibrated size, then it is resized as ``ingest --scale``
    resizes (INTER_AREA), so a live run sees the pixels an ingested bag of the same videos holds."""
    folders = _folders(tmp_path, 1, size=(32, 24))
    frame = cv2.imread(str(next((tmp_path / 'cam0').iterdir())))
    frame[5:9, 3:20] = (0, 255, 30)  # an edge to average
    cv2.imwrite(str(next((tmp_path / 'cam0').iterdir())), frame)
    source = InProcessSource(['cam0', 'cam1'], folders, sizes=[(32, 24), (32, 24)], resize=[(16, 12), None])
    try:
        _, images = source.read()
    finally:
        source.close()
    expected = cv2.cvtColor(cv2.resize(frame, (16, 12), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)
    assert images['cam0'].shape == (12, 16, 3) and np.array_equal(images['cam0'], expected)
    assert images['cam1'].shape == (24, 32, 3)  # no resize asked
    wrong = InProcessSource(['cam0', 'cam1'], folders, sizes=[(64, 48), (32, 24)], resize=[(32, 24), None])
    try:
        with pytest.raises(VideoError, match=r'camera cam0: .* gives 32x24 frames, the rig camera is 64x48'):
            wrong.read()  # the check is on the calibrated size, not the tracked one
    finally:
        wrong.close()


def test_looped_sources_continue_one_period_after_the_last_frame(tmp_path):
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path, 2), fps=10.0, loop=True)
    try:
        stamps = [source.read()[0].stamp_ns for _ in range(4)]
    finally:
        source.close()
    assert np.diff(stamps).tolist() == [100_000_000] * 3


def test_a_wrong_frame_size_or_source_count_is_a_clear_error(tmp_path):
    folders = _folders(tmp_path)
    source = InProcessSource(['cam0', 'cam1'], folders, sizes=[(32, 24), (640, 480)])
    try:
        with pytest.raises(VideoError, match=r'camera cam1: source .* gives 32x24 frames, the rig camera is 640x480'):
            source.read()
    finally:
        source.close()
    with pytest.raises(VideoError, match=r'2 cameras .* but 1 sources'):
        InProcessSource(['cam0', 'cam1'], folders[:1])
    with pytest.raises(VideoError, match='camera cam1: no image files'):
        InProcessSource(['cam0', 'cam1'], [folders[0], str(tmp_path / 'empty*')])


def test_a_live_source_behind_its_frame_rate_skips_the_overdue_sets_unread_and_counts_them(tmp_path):
    """Paced (live), a set handed over late makes the next read go past the sets already due, as a
    camera drops frames; every frame of the take is either handed over or counted skipped, and the
    stamps stay the frames' own video times."""
    n = 12
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path, n), fps=50.0)
    got, reported = [], []

    def slow_core(item, images):
        got.append((item, images))
        time.sleep(0.1)  # five frame periods: the next sets are overdue when it returns

    try:
        sets = source.run(slow_core, threading.Event(), pace=True, skipped=reported.append)
    finally:
        source.close()
    indices = [item.index for item, _ in got]
    assert source.skipped > 0 and sum(reported) == source.skipped
    assert sets == len(got) and sets + source.skipped == n
    assert indices[0] == 0 and all(b - a > 1 for a, b in zip(indices, indices[1:]))
    base = got[0][0].stamp_ns
    assert [item.stamp_ns - base for item, _ in got] == [k * 20_000_000 for k in indices]
    for k, (_, images) in zip(indices, got):
        assert images['cam0'][0, 0].tolist() == [10 * k, 0, 200]  # the image of frame k, not of the one read next


def test_a_paced_set_is_stamped_with_its_due_time_however_long_the_first_read_takes(tmp_path):
    """Stamps are when the sets are due (what latency is measured from), so a set is never handed
    over before its stamp, also when opening and decoding the first frames is slow."""
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path, 5), fps=50.0)
    advance = source._advance
    calls = []

    def slow_first(step):
        calls.append(1)
        if len(calls) == 1:
            time.sleep(0.05)  # a slow first decode: 2.5 frame periods
        return advance(step)

    source._advance = slow_first
    handed = []
    try:
        source.run(lambda item, images: handed.append((item, time.time_ns())), threading.Event(), pace=True)
    finally:
        source.close()
    assert handed and source.sets + source.skipped == 5
    for item, at_ns in handed:
        assert item.stamp_ns <= at_ns + 1_000_000, (item.index, (item.stamp_ns - at_ns) / 1e6)  # 1 ms: timer slack
    base = handed[0][0].stamp_ns
    assert [item.stamp_ns - base for item, _ in handed] == [k * 20_000_000 for k in (i.index for i, _ in handed)]


def test_a_replay_never_skips(tmp_path):
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path, 4), fps=50.0)
    got = []
    try:
        source.run(lambda item, images: (got.append(item.index), time.sleep(0.1)), threading.Event(), pace=False)
    finally:
        source.close()
    assert got == [0, 1, 2, 3] and source.skipped == 0


def test_a_paced_file_source_starts_its_frame_clock_at_the_trackers_first_result(tmp_path):
    """The first set is slow for a tracker (it estimates its colour densities); a take from files
    waits for that first result instead of going past the frames due meanwhile."""
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path, 6), fps=50.0)
    first_done = threading.Event()
    got, clocks = [], []

    def core(item, images):
        got.append((item.index, time.monotonic(), item.stamp_ns))
        clocks.append(item.clock_ns)
        if item.index == 0:  # the first result comes after ten frame periods
            threading.Timer(0.2, first_done.set).start()

    try:
        lines = []
        source.run(core, threading.Event(), pace=True, started=first_done, note=lines.append)
    finally:
        source.close()
    assert [k for k, _, _ in got] == list(range(6)) and source.skipped == 0
    assert got[1][1] - got[0][1] >= 0.2  # frame 1 waited for the first result
    # ... and is stamped so: the frames after the first one by the wait later than their video time.
    assert source.start_shift_ns >= 200_000_000
    assert [stamp - got[0][2] for _, _, stamp in got[1:]] == [k * 20_000_000 + source.start_shift_ns for k in range(1, 6)]
    # The take's own clock does not pause: what the tracker predicts the motion with (a 100 Hz
    # take's frame 1 stamped 132 ms after frame 0 makes it expect a thirteenth of the motion).
    assert [c - got[0][2] for c in clocks] == [k * 20_000_000 for k in range(6)]
    # What maps a stamp back to its frame (bench-nodes reads these lines from the tracker's log).
    assert lines == [f'in-process source: frame 0 stamped {got[0][2]} ns (frame k: + its video time)',
                     f'in-process source: frame clock started at the first result, frames after 0 stamped '
                     f'{source.start_shift_ns} ns later']
    # Without the wait the same slow start goes past the frames due meanwhile.
    (tmp_path / 'again').mkdir()
    source = InProcessSource(['cam0', 'cam1'], _folders(tmp_path / 'again', 20), fps=50.0)
    got = []
    try:
        source.run(lambda item, images: (got.append((item.index, 0)), item.index == 0 and time.sleep(0.2)),
                   threading.Event(), pace=True)
    finally:
        source.close()
    assert source.skipped > 0 and got[1][0] > 1
