"""The tracker's DiagnosticArray content, from a health snapshot (no node needed)."""

from __future__ import annotations

import collections

from constrained_mocap_ros.bag import typestore
from constrained_mocap_ros.pipeline.diagnostics import ERROR, OK, WARN, CameraStats, TrackerHealth, tracker_diagnostics


def health(**changes) -> TrackerHealth:
    values = dict(now=100.0, stale_timeout=1.0, published_times=[98.0, 99.0, 100.0], latencies_ms=[10.0, 30.0],
                  pipeline_ms=[5.0], converged=[True, False], counters=collections.Counter(sets_tracked=3),
                  sync_messages_dropped=0, queue_depth=0, last_result=None,
                  cameras={'cam0': CameraStats(received=3, last_arrival=99.9, info_problem='')},
                  tracking=True, waiting='', input_failed=False, inputs={'model': 'cyclist (/mocap/model)'})
    values.update(changes)
    return TrackerHealth(**values)


def statuses(array) -> dict:
    # A CDR round trip: what a subscriber of /diagnostics gets.
    ts = typestore()
    array = ts.deserialize_cdr(ts.serialize_cdr(array, array.__msgtype__), array.__msgtype__)
    return {s.name: (s.level, s.message, {kv.key: kv.value for kv in s.values}) for s in array.status}


def test_a_tracking_node_with_a_live_camera_is_ok() -> None:
    got = statuses(tracker_diagnostics(health(), 5_000_000_123))
    level, message, values = got['tracker: pipeline']
    assert (level, message) == (OK, 'ok')
    assert values['rate_hz'] == '1.00' and values['latency_stamp_to_publish_ms_mean'] == '20.00'
    assert values['converged_ratio'] == '0.500' and values['model'] == 'cyclist (/mocap/model)'
    assert got['tracker: camera cam0'][:2] == (OK, 'ok')


def test_stale_cameras_and_waiting_for_inputs_are_reported() -> None:
    cams = {'cam0': CameraStats(received=3, last_arrival=90.0, info_problem=''),
            'cam1': CameraStats(received=3, last_arrival=99.9, info_problem='')}
    level, message, _ = statuses(tracker_diagnostics(health(cameras=cams), 1))['tracker: pipeline']
    assert level == WARN and 'cameras stale: cam0' in message
    cam0 = statuses(tracker_diagnostics(health(cameras=cams), 1))['tracker: camera cam0']
    assert cam0[0] == WARN and 'no image for 10.0 s' in cam0[1]
    waiting = health(tracking=False, waiting='waiting for /mocap/rig', counters=collections.Counter(sets_dropped_waiting=2))
    level, message, _ = statuses(tracker_diagnostics(waiting, 1))['tracker: pipeline']
    assert level == WARN and message == 'waiting for /mocap/rig; 2 frame sets dropped'
    level, _, _ = statuses(tracker_diagnostics(health(tracking=False, input_failed=True), 1))['tracker: pipeline']
    assert level == ERROR
