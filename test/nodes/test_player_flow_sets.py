"""bag_player flow control: which frame sets are in flight (pure class, no DDS)."""
from __future__ import annotations

from constrained_mocap_ros.nodes.bag_player import FrameSetsInFlight

MS = 1_000_000
CAMS = ['/cam0/image_raw', '/cam1/image_raw', '/cam2/image_raw']


def test_exact_stamps_without_slop_and_close_stamps_with_it():
    exact = FrameSetsInFlight(CAMS, 0)
    for cam in CAMS[:2]:
        exact.sent(cam, 100 * MS)
    assert len(exact) == 0  # the set still needs cam2's image: that one must never wait
    exact.sent(CAMS[2], 100 * MS)
    assert exact.stamps == {100 * MS}
    # Software-synchronised rig: each camera stamps its image itself, less than the slop apart.
    jittered = FrameSetsInFlight(CAMS, 5 * MS)
    for cam, stamp in zip(CAMS, (100, 102, 98), strict=True):
        jittered.sent(cam, stamp * MS)
    assert jittered.stamps == {102 * MS}  # a set is stamped with its newest image, as the tracker's
    # Without the slop these are three lonely images: none is a set yet.
    lonely = FrameSetsInFlight(CAMS, 0)
    for cam, stamp in zip(CAMS, (100, 102, 98), strict=True):
        lonely.sent(cam, stamp * MS)
    assert len(lonely) == 0


def test_a_set_missing_an_image_is_in_flight_once_the_next_set_is_complete_and_acks_clear():
    window = FrameSetsInFlight(CAMS, 5 * MS)
    window.sent(CAMS[0], 100 * MS)
    window.sent(CAMS[1], 101 * MS)  # cam2's image of this frame was dropped
    assert len(window) == 0
    for cam, stamp in zip(CAMS, (133, 134, 132), strict=True):
        window.sent(cam, stamp * MS)
    assert window.stamps == {101 * MS, 134 * MS}  # the partial set and the complete one
    window.sent(CAMS[0], 166 * MS)
    window.finish()  # end of the bag: the tracker's partial timeout makes a set of the rest
    assert window.stamps == {101 * MS, 134 * MS, 166 * MS}
    window.acked(134 * MS)  # the tracker acknowledges a set: it and every older one are done
    assert window.stamps == {166 * MS}
    window.restart()
    assert len(window) == 0
    assert len(FrameSetsInFlight([], 0)) == 0  # no flow topics: nothing paced
