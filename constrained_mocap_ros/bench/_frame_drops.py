"""Which frame sets of a take a benchmark tracks: every one, every K-th, or an irregular pattern of gaps.

A live tracker that cannot keep up works on the newest complete set and drops the ones in
between (``mode: live``), so it sees the motion at gaps of several frames, and irregular ones (at
30 Hz, 7 x VGA on this machine: 100 of 391 sets tracked, gaps of 2-6 sets). ``--stride K`` and
``--gaps G1,G2,...`` of ``bench tracker`` and ``bench accuracy`` replay that offline and
deterministically: frame 0, then ``G1`` frames later, then ``G2`` later, ... (the list cycled);
``--stride K`` is ``--gaps K``.
"""
from __future__ import annotations

import argparse

__all__ = ['describe_gaps', 'frame_gaps', 'frames_for', 'gaps_arg', 'tracked_indices']


def gaps_arg(text: str) -> tuple[int, ...]:
    """``'10,13,17'`` -> ``(10, 13, 17)``, the ``--gaps`` type (each gap >= 1 frame)."""
    try:
        gaps = tuple(int(v) for v in text.split(','))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f'--gaps must be comma-separated frame counts, e.g. 10,13,17; got {text!r}') from err
    if not gaps or min(gaps) < 1:
        raise argparse.ArgumentTypeError(f'--gaps: every gap must be >= 1 frame, got {text!r}')
    return gaps


def frame_gaps(stride: int, gaps: tuple[int, ...] | None) -> tuple[int, ...]:
    """The gap pattern of ``--stride`` / ``--gaps`` (``--gaps`` wins; a stride below 1 exits naming it)."""
    if gaps:
        return tuple(int(g) for g in gaps)
    if int(stride) < 1:
        raise SystemExit(f'--stride must be >= 1, got {stride}')
    return (int(stride),)


def tracked_indices(frames: int, gaps: tuple[int, ...]) -> list[int]:
    """Indices (< ``frames``) of the frame sets tracked: 0, then ``gaps`` cycled.

    >>> tracked_indices(12, (2, 3))
    [0, 2, 5, 7, 10]
    """
    out, i, k = [], 0, 0
    while i < frames:
        out.append(i)
        i += gaps[k % len(gaps)]
        k += 1
    return out


def frames_for(tracked: int, gaps: tuple[int, ...]) -> int:
    """Frame sets a take needs so that ``tracked`` sets are tracked after the first (``bench tracker``)."""
    return 1 + sum(gaps[k % len(gaps)] for k in range(tracked))


def describe_gaps(gaps: list[int] | tuple[int, ...]) -> str:
    """The line the benchmarks print for the frame sets tracked."""
    return f'tracked every {gaps[0]}-th frame set' if len(gaps) == 1 else f'tracked at gaps of {list(gaps)} frame sets (cycled)'
