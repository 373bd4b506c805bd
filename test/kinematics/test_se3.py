"""Exponential/logarithm round trips, the twist order and the adjoint."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, logm

from constrained_mocap_ros.kinematics import (
    adjoint,
    exp_se3,
    exp_so3,
    hat3,
    hat6,
    joint_twist,
    log_se3,
    log_so3,
    vee3,
    vee6,
)


def test_twist_order_is_omega_then_v() -> None:
    # A pure translation twist has its three last components set and rotates nothing.
    motion = exp_se3([0.0, 0.0, 0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(motion[:3, :3], np.eye(3))
    np.testing.assert_allclose(motion[:3, 3], [1.0, 2.0, 3.0])
    # A rotation about z by pi/2 comes from the first three components.
    motion = exp_se3([0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(motion[:3, :3] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)


def test_hat_vee_round_trip_and_cross_product() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 10, 3))
    np.testing.assert_allclose(np.einsum('nij,nj->ni', hat3(a), b), np.cross(a, b))
    np.testing.assert_allclose(vee3(hat3(a)), a)
    xi = rng.normal(size=(10, 6))
    np.testing.assert_allclose(vee6(hat6(xi)), xi)


def test_exp_matches_matrix_exponential() -> None:
    rng = np.random.default_rng(1)
    for xi in rng.normal(size=(20, 6)):
        np.testing.assert_allclose(exp_se3(xi), expm(hat6(xi)), atol=1e-12)
        np.testing.assert_allclose(exp_so3(xi[:3]), expm(hat3(xi[:3])), atol=1e-12)


def test_paper_translation_formula_for_unit_twist() -> None:
    # t = (I - R)(omega x v) + omega omega^T v theta  (the paper's Rodrigues form, unit omega).
    rng = np.random.default_rng(2)
    omega = rng.normal(size=3)
    omega /= np.linalg.norm(omega)
    v = rng.normal(size=3)
    theta = 0.7
    motion = exp_se3(np.concatenate([omega, v]) * theta)
    rot = motion[:3, :3]
    expected = (np.eye(3) - rot) @ np.cross(omega, v) + omega * (omega @ v) * theta
    np.testing.assert_allclose(motion[:3, 3], expected, atol=1e-12)


@pytest.mark.parametrize('angle', [0.0, 1e-10, 1e-5, 0.3, 2.0, np.pi - 1e-6, np.pi - 1e-3])
def test_log_exp_round_trip(angle: float) -> None:
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    xi = np.concatenate([axis * angle, rng.normal(size=3)])
    np.testing.assert_allclose(exp_se3(log_se3(exp_se3(xi))), exp_se3(xi), atol=1e-9)
    np.testing.assert_allclose(exp_so3(log_so3(exp_so3(axis * angle))), exp_so3(axis * angle), atol=1e-9)


def test_log_matches_matrix_logarithm_batched() -> None:
    rng = np.random.default_rng(4)
    xi = rng.normal(size=(8, 6)) * 0.5
    logs = log_se3(exp_se3(xi))
    for one, expected in zip(logs, xi):
        np.testing.assert_allclose(one, expected, atol=1e-10)
        np.testing.assert_allclose(hat6(one), np.real(logm(expm(hat6(expected)))), atol=1e-8)


def test_adjoint_moves_twists() -> None:
    rng = np.random.default_rng(5)
    g = exp_se3(rng.normal(size=6))
    xi = rng.normal(size=6)
    np.testing.assert_allclose(hat6(adjoint(g) @ xi), g @ hat6(xi) @ np.linalg.inv(g), atol=1e-12)


def test_joint_twist_rotates_about_its_point() -> None:
    q = np.array([0.3, -0.2, 1.0])
    motion = exp_se3(joint_twist([0.0, 0.0, 1.0], q) * 1.1)
    np.testing.assert_allclose(motion[:3, :3] @ q + motion[:3, 3], q, atol=1e-12)


@pytest.mark.parametrize('scale', [0.0, 1e-10, 1e-6, 1e-3, 1.0, 3.0])
def test_exp_of_one_twist_equals_the_batched_exp(scale: float) -> None:
    """One twist (a pose increment) takes a scalar path; it must give the batched result."""
    xi = np.random.default_rng(7).normal(size=(20, 6)) * scale
    batched = exp_se3(xi)
    for x, expected in zip(xi, batched):
        np.testing.assert_allclose(exp_se3(x), expected, rtol=0, atol=1e-14)
