"""bag_player flow control: which flow messages open a new frame set (pure function, no DDS)."""
from __future__ import annotations

from constrained_mocap_ros.nodes.bag_player import starts_frame_set

MS = 1_000_000


def test_exact_stamps_without_slop_and_close_stamps_with_it():
    in_flight = {100 * MS}
    # Hardware-triggered rig: the same stamp is the same set, any other stamp a new one.
    assert not starts_frame_set(100 * MS, in_flight, None)
    assert starts_frame_set(102 * MS, in_flight, None)
    # Software-synchronised rig: another camera's image 2 ms (or 3 ms before) joins the set in flight.
    assert not starts_frame_set(102 * MS, in_flight, None, slop_ns=5 * MS)
    assert not starts_frame_set(97 * MS, in_flight, None, slop_ns=5 * MS)
    assert starts_frame_set(105 * MS, in_flight, None, slop_ns=5 * MS)  # slop exclusive, as the sync's
    assert starts_frame_set(110 * MS, in_flight, None, slop_ns=5 * MS)
    # Older than an acknowledged set: never waits.
    assert not starts_frame_set(90 * MS, set(), 95 * MS, slop_ns=5 * MS)
    assert starts_frame_set(96 * MS, set(), 95 * MS)
