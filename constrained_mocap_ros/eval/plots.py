"""The paper's evaluation figures as PNG files (matplotlib, Agg backend).

* :func:`plot_feet_trajectories`: feet trajectories in 3D, estimate vs ground truth (paper Fig. 10).
* :func:`plot_constraint_distances`: constraint distance over time, with and without constraints
  (paper Fig. 12, boot-binding; any constraint set).
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

__all__ = ['equal_scale_limits', 'plot_constraint_distances', 'plot_feet_trajectories']


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def plot_feet_trajectories(
    path: str | Path,
    names: Sequence[str],
    estimate: npt.NDArray[np.float64],
    truth: npt.NDArray[np.float64] | None = None,
    compare: npt.NDArray[np.float64] | None = None,
    *,
    title: str = 'Feet trajectories',
    circles: Sequence[tuple[str, object]] = (),
) -> Path:
    """3D trajectories of K points; arrays of shape (F, K, 3) in metres (plotted in mm).

    ``circles`` are ``(label, eval.metrics.Circle)`` pairs drawn as thin black circles (the pedal
    circle fitted to a tracked foot, paper Fig. 10).
    """
    plt = _plt()
    fig = plt.figure(figsize=(10, 6))
    ax = fig.add_axes((0.0, 0.02, 0.6, 0.9), projection='3d')
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    drawn = []
    for k, name in enumerate(names):
        c = colors[k % len(colors)]
        e = estimate[:, k] * 1e3
        ax.plot(e[:, 0], e[:, 1], e[:, 2], color=c, lw=1.5, label=f'{name} (tracked)')
        drawn.append(e)
        if truth is not None:
            t = truth[:, k] * 1e3
            ax.plot(t[:, 0], t[:, 1], t[:, 2], color=c, lw=0.8, ls='--', label=f'{name} (truth)')
            drawn.append(t)
        if compare is not None:
            q = compare[:, k] * 1e3
            ax.plot(q[:, 0], q[:, 1], q[:, 2], color=c, lw=0.8, ls=':', label=f'{name} (no constraints)')
            drawn.append(q)
    for label, circle in circles:
        normal = np.asarray(circle.normal, dtype=np.float64)
        e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(normal, e1)
        phi = np.linspace(0.0, 2.0 * np.pi, 121)[:, None]
        ring = (np.asarray(circle.centre) + circle.radius_m * (np.cos(phi) * e1 + np.sin(phi) * e2)) * 1e3
        ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color='black', lw=0.8,
                label=f'{label}: fitted circle r={circle.radius_m * 1e3:.0f} mm, rms {circle.rms_m * 1e3:.1f} mm')
        drawn.append(ring)
    _equal_scale(ax, drawn)
    ax.set_xlabel('x (mm)')
    ax.set_ylabel('y (mm)')
    ax.set_zlabel('z (mm)')
    ax.set_title(title)
    # Beside the axes, not over the paths.
    ax.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.02, 0.95), borderaxespad=0.0)
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches='tight')
    plt.close(fig)
    return out


def equal_scale_limits(arrays: Sequence[npt.NDArray[np.float64]]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Axis limits (3, 2) and box aspect (3,) that give x, y and z the same scale (a circle looks round).

    Args:
        arrays: point arrays of shape (N, 3); NaN rows are ignored.
    """
    pts = np.concatenate([np.asarray(a, dtype=np.float64).reshape(-1, 3) for a in arrays] or [np.zeros((1, 3))])
    pts = pts[np.isfinite(pts).all(axis=1)]
    if not len(pts):
        pts = np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    # A flat axis still gets a tenth of the largest span (and 1 for a single point).
    span = np.maximum(span, 0.1 * span.max() if span.max() > 0 else 1.0) * 1.05
    centre = (lo + hi) / 2.0
    limits = np.stack([centre - span / 2.0, centre + span / 2.0], axis=1)
    return limits, span


def _equal_scale(ax, arrays: Sequence[npt.NDArray[np.float64]]) -> None:
    limits, aspect = equal_scale_limits(arrays)
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect(tuple(aspect))


def plot_constraint_distances(
    path: str | Path,
    times_s: npt.NDArray[np.float64],
    series: Mapping[str, npt.NDArray[np.float64]],
    compare: Mapping[str, npt.NDArray[np.float64]] | None = None,
    compare_times_s: npt.NDArray[np.float64] | None = None,
    *,
    title: str = 'Constraint distance',
) -> Path:
    """Distance (mm) of each constraint set over time, with constraints (solid) and without (dashed)."""
    plt = _plt()
    names = list(series)
    fig, axes = plt.subplots(max(1, len(names)), 1, figsize=(8, 2.2 * max(1, len(names))), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ax.plot(times_s, series[name], lw=1.2, label='with constraints')
        if compare is not None and name in compare:
            ct = compare_times_s if compare_times_s is not None else times_s
            ax.plot(ct, compare[name], lw=1.0, ls='--', label='without constraints')
        ax.set_ylabel(f'{name}\n(mm)', fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel('time (s)')
    axes[0, 0].set_title(title)
    out = Path(path)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
