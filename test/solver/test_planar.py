"""The planar pedal example (paper section 3.1): closed form, feasible range, soft-constraint solve."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from constrained_mocap_ros.solver.planar import (
    CIRCLE_CENTER,
    end_effector,
    feasible_theta1_range,
    paper_end_effector,
    solve_pedal,
    theta2_closed_form,
)


def _circle_gap(t1, t2):
    return np.linalg.norm(end_effector(t1, t2) - CIRCLE_CENTER, axis=-1) - 1.0


def test_feasible_range_is_plus_minus_acos_two_thirds() -> None:
    lo, hi = feasible_theta1_range()
    assert hi == pytest.approx(0.8410686706, abs=1e-9) and lo == -hi
    assert np.isfinite(theta2_closed_form(np.array([lo, hi]) * (1 - 1e-12))).all()
    assert np.isnan(theta2_closed_form(np.array([lo, hi]) * 1.001)).all()
    # Beyond the range the knee is more than 3 from C: no theta_2 reaches the circle.
    for t1 in (hi * 1.01, lo * 1.01):
        gaps = _circle_gap(t1, np.linspace(-np.pi, np.pi, 2001))
        assert np.all(np.abs(gaps) > 1e-6) and np.all(np.sign(gaps) == np.sign(gaps[0]))


@pytest.mark.parametrize('branch', [1, -1])
def test_closed_form_puts_the_foot_on_the_circle(branch: int) -> None:
    lo, hi = feasible_theta1_range()
    t1 = np.linspace(lo, hi, 201)
    np.testing.assert_allclose(_circle_gap(t1, theta2_closed_form(t1, branch)), 0.0, atol=1e-12)


def test_closed_form_matches_independent_root_finding() -> None:
    lo, hi = feasible_theta1_range()
    for t1 in np.linspace(lo, hi, 23)[1:-1]:
        # All roots in theta_2 of eq. 12, bracketed on a fine grid and refined.
        grid = np.linspace(-np.pi, np.pi, 4001)
        g = _circle_gap(t1, grid)
        roots = [brentq(lambda x: _circle_gap(t1, x), a, b, xtol=1e-14)
                 for a, b, ga, gb in zip(grid, grid[1:], g, g[1:]) if ga * gb < 0]
        if abs(t1) < 1e-9:  # leg stretched: a double root at 0
            continue
        closed = sorted(np.angle(np.exp(1j * theta2_closed_form(t1, b))) for b in (1, -1))
        np.testing.assert_allclose(sorted(roots), closed, atol=1e-9)


def test_paper_eq_13_is_the_plus_branch() -> None:
    lo, hi = feasible_theta1_range()
    t1 = np.linspace(lo, hi, 101)
    np.testing.assert_allclose(paper_end_effector(t1), end_effector(t1, theta2_closed_form(t1, 1)), atol=1e-12)
    assert np.abs(paper_end_effector(t1) - end_effector(t1, theta2_closed_form(t1, -1))).max() > 0.5


@pytest.mark.parametrize('branch', [1, -1])
def test_soft_constraint_solve_matches_closed_form_across_range(branch: int) -> None:
    lo, hi = feasible_theta1_range()
    for t1 in np.linspace(lo, hi, 15)[1:-1]:
        expected = float(theta2_closed_form(t1, branch))
        # Start off the circle; the soft constraint brings the foot back onto it.
        sol = solve_pedal(t1, expected + 0.05)
        assert sol.converged
        assert abs(sol.theta1 - t1) < 1e-9
        tol = 1e-6 if abs(t1) < 1e-3 else 1e-9  # theta_1 = 0 is the stretched-leg singularity
        assert abs(sol.theta2 - expected) < tol, (t1, sol.theta2, expected)
        assert sol.circle_distance < 1e-9 and sol.pedal_distance < 1e-9


def test_soft_constraint_solve_near_the_range_ends() -> None:
    lo, hi = feasible_theta1_range()
    for t1 in (0.98 * lo, 0.98 * hi):
        for branch in (1, -1):
            expected = float(theta2_closed_form(t1, branch))
            sol = solve_pedal(t1, expected + 0.01)
            assert abs(sol.theta2 - expected) < 1e-7 and sol.circle_distance < 1e-9
