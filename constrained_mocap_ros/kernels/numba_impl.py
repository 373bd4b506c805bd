"""Compiled (numba) kernels of the tracker's hot path; select them through :mod:`constrained_mocap_ros.kernels`.

Each function does what the numpy reference named in its docstring does, sample by sample in one
loop (same formulas, same rounding: ``np.rint`` is numpy's round-half-to-even), so the results
agree to round-off. Arrays in, arrays out, compiled in nopython mode for the one signature given
(callers pass C-contiguous float64 / int64 arrays), eagerly at import and cached on disk.

The kernels live in modules by what they work on (:mod:`.numba_silhouette`, :mod:`.numba_forces`,
:mod:`.numba_solver`, :mod:`.numba_step`, :mod:`.numba_densities`, :mod:`.numba_kinematics`); this module is the one namespace the rest of the
package calls them through (``kernels.numba_kernels().<name>``).
"""
from __future__ import annotations

from .numba_densities import (blend_density_rows, density_histograms, density_masks, density_ratio_table, lab_bin_index,
                              seen_ratio_table, smooth_histograms)
from .numba_kinematics import forward_kinematics
from .numba_forces import (force_lines, force_split, linear_luminance, plucker_from_normalised, reprojected_force_lines,
                           undistort_normalised)
from .numba_silhouette import (camera_view_box, contour_samples, posed_vertices, project_points, region_log_ratio_sum, silhouette_labels,
                               silhouette_labels_kept, project_parts, transform_points)
from .numba_solver import (damped_solve, data_distances, data_normal_equations, line_row_checks, pair_normal_equations,
                           pair_residuals, point_line_jacobian, point_line_residuals, row_norms, segment_normal_equations,
                           target_row_checks)
from .numba_step import STEP_STATUS, lm_step

__all__ = ['contour_samples', 'force_split', 'lab_bin_index', 'plucker_from_normalised', 'project_points',
           'density_histograms', 'point_line_jacobian', 'point_line_residuals', 'region_log_ratio_sum', 'segment_normal_equations',
           'silhouette_labels', 'transform_points', 'smooth_histograms', 'blend_density_rows', 'density_ratio_table', 'row_norms', 'line_row_checks',
           'force_lines', 'linear_luminance', 'undistort_normalised', 'posed_vertices', 'forward_kinematics', 'data_normal_equations',
           'data_distances', 'camera_view_box', 'silhouette_labels_kept', 'project_parts', 'damped_solve',
           'pair_residuals', 'pair_normal_equations', 'STEP_STATUS', 'lm_step', 'target_row_checks', 'reprojected_force_lines', 'density_masks', 'seen_ratio_table']
