"""Five-axis model, inverse kinematics, identification and planning (pure kinematics)."""

from __future__ import annotations

import numpy as np
import pytest

from seeprobe.kinematics import (
    NAMES,
    PARAMETERS,
    IdentificationError,
    PlanningError,
    PlatformGeometry,
    UnreachablePose,
    check_pose_set,
    forward,
    free_mask,
    identify,
    inverse_closed_form,
    plan_circle,
    plan_focus_poses,
    plan_identification,
    pose_errors,
    validation_errors,
)
from seeprobe.kinematics.se3 import inv_T, pose_from_t_rotvec, rot_about_line, rot_axis_angle

GEOM = PlatformGeometry.paper()
FOCUS = np.array([0.0, 0.0, 200.0])


def _random_phi(rng: np.random.Generator, scale_mm: float = 0.05, scale_deg: float = 0.05):
    phi = np.array([rng.normal(0, scale_mm if p.unit == "mm" else np.radians(scale_deg)) for p in PARAMETERS])
    phi[~free_mask()] = 0.0
    return phi


def _noisy(T: np.ndarray, rng: np.random.Generator, sigma_t_mm, sigma_r_rad) -> np.ndarray:
    out = T.copy()
    for i in range(T.shape[0]):
        r = rng.normal(0, sigma_r_rad, 3)
        out[i, :3, :3] = rot_axis_angle(r / np.linalg.norm(r), np.linalg.norm(r)) @ T[i, :3, :3]
        out[i, :3, 3] += rng.normal(0, 1, 3) * sigma_t_mm
    return out


def test_home_pose_is_the_chain_of_the_issue():
    T = forward([0, 0, 0, 0, 0], GEOM)[0]
    # camera 200 mm above the table looking down (180° about X); target origin at (-13, 13, 0)
    np.testing.assert_allclose(T[:3, 3], [-13.0, -13.0, 200.0], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_rot_about_line_right_hand_rule_and_fixed_points():
    u, p = np.array([1.0, 0, 0]), np.array([0, 0, -60.0])
    T = rot_about_line(u, p, np.radians(90.0))
    np.testing.assert_allclose(T[:3, :3] @ p + T[:3, 3], p, atol=1e-12)  # points on the line stay
    # +90° about +X takes +Y to +Z
    np.testing.assert_allclose(T[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_a_tilt_moves_the_table_about_the_a_line():
    # turning A by 90° takes the C-table origin (60 mm above the A-line) to y = -60, z = -60
    T_M_target_0 = forward([0, 0, 0, 0, 0], GEOM)[0]
    T_M_cam = pose_from_t_rotvec([0, 0, 200], [180, 0, 0])
    T = T_M_cam @ forward([0, 0, 0, 90, 0], GEOM)[0]
    board_origin_C = np.array([-13.0, 13.0, 0.0])
    expected = rot_about_line([1, 0, 0], [0, 0, -60], np.radians(90))
    np.testing.assert_allclose(T[:3, 3], expected[:3, :3] @ board_origin_C + expected[:3, 3])
    assert T_M_target_0.shape == (4, 4)


@pytest.mark.parametrize("seed", [0, 1])
def test_inverse_kinematics_round_trip_for_any_phi(seed):
    rng = np.random.default_rng(seed)
    Q = np.column_stack([rng.uniform(-20, 20, (8, 3)), rng.uniform(-30, 30, 8), rng.uniform(-170, 170, 8)])
    phi = _random_phi(rng, 0.5, 0.5)
    T = forward(Q, GEOM, phi)
    np.testing.assert_allclose(inverse_closed_form(T, GEOM, phi), Q, atol=1e-9)


def test_inverse_kinematics_keeps_c_on_the_branch_of_its_reference_across_180_deg():
    # a trajectory through C = 180 deg must not jump a full turn of the table
    Q = np.array([[1.0, -2.0, 3.0, 10.0, c] for c in (170.0, 180.0, 190.0, 200.0)])
    T = forward(Q, GEOM)
    np.testing.assert_allclose(inverse_closed_form(T, GEOM, c_reference_deg=180.0), Q, atol=1e-9)
    assert inverse_closed_form(T, GEOM)[2, 4] == pytest.approx(-170.0)  # default reference 0


def test_focus_poses_on_the_identified_phi_hold_the_point_at_focus():
    phi = _random_phi(np.random.default_rng(3), 0.5, 0.5)
    Q = plan_focus_poses([0.0, 20.0, -15.0], [0.0, 90.0, -120.0], GEOM, FOCUS, phi=phi)
    np.testing.assert_allclose(forward(Q, GEOM, phi)[:, :3, 3], np.tile(FOCUS, (3, 1)), atol=1e-9)
    assert not np.allclose(forward(Q, GEOM)[:, :3, 3], FOCUS, atol=1e-3)  # phi matters


def test_unreachable_orientation_is_refused():
    T = forward([0, 0, 0, 10, 20], GEOM)[0]
    T[:3, :3] = rot_axis_angle(np.array([0, 1.0, 0]), np.radians(20)) @ T[:3, :3]  # a B turn
    with pytest.raises(UnreachablePose):
        inverse_closed_form(T, GEOM)


def test_planned_poses_hold_the_target_origin_at_focus():
    plan = plan_identification(GEOM, 30, focus_point_cam_mm=FOCUS, rng=np.random.default_rng(1))
    np.testing.assert_allclose(forward(plan.Q, GEOM)[:, :3, 3], np.tile(FOCUS, (30, 1)), atol=1e-9)
    assert plan.rank == int(free_mask().sum())
    assert np.ptp(plan.Q[:, 3]) > 40 and np.ptp(plan.Q[:, 4]) > 300


def test_o1_planning_does_not_lower_o1():
    rng = np.random.default_rng(2)
    plain = plan_identification(GEOM, 25, focus_point_cam_mm=FOCUS, rng=rng)
    best = plan_identification(
        GEOM,
        25,
        focus_point_cam_mm=FOCUS,
        rng=np.random.default_rng(2),
        optimise_o1=True,
        n_candidates=150,
    )
    assert best.observability_o1 >= 0.95 * plain.observability_o1


def test_bad_pose_sets_are_refused_before_motion():
    free = free_mask()
    with pytest.raises(IdentificationError, match="too few poses"):
        check_pose_set(np.zeros((3, 5)), GEOM, free)
    # C never turns: the C-line location cannot be told from the target mount
    Q = np.column_stack([np.zeros((20, 3)), np.linspace(-30, 30, 20), np.zeros(20)])
    with pytest.raises(IdentificationError, match="rank-deficient"):
        check_pose_set(Q, GEOM, free)
    # every parameter free: the merged ones make the Jacobian singular
    plan = plan_identification(GEOM, 30, focus_point_cam_mm=FOCUS)
    with pytest.raises(IdentificationError, match="rank-deficient"):
        check_pose_set(plan.Q, GEOM, np.ones(len(NAMES), bool))
    small = PlatformGeometry.paper()
    object.__setattr__(small, "limits", {**small.limits, "y_mm": (-5.0, 5.0)})
    with pytest.raises(PlanningError, match="y_mm"):
        plan_identification(small, 30, focus_point_cam_mm=FOCUS)


@pytest.mark.parametrize("method", ["gauss-newton", "lm"])
def test_identification_recovers_phi_within_its_std(method):
    rng = np.random.default_rng(7)
    phi = _random_phi(rng)
    plan = plan_identification(GEOM, 40, focus_point_cam_mm=FOCUS, rng=rng)
    T = _noisy(forward(plan.Q, GEOM, phi), rng, np.array([1e-3, 1e-3, 3e-3]), 1e-5)
    res = identify(plan.Q, T, GEOM, method=method)
    z = (res.phi - phi)[res.free] / res.std[res.free]
    assert res.converged and np.all(np.abs(z) < 4.5), z
    assert res.residual_rms_after["position_um"] < 5.0 < res.residual_rms_before["position_um"]
    assert 0.5 < res.sigma0_squared < 2.0


def test_validation_reduces_errors_on_the_circle():
    rng = np.random.default_rng(3)
    phi = _random_phi(rng)
    plan = plan_identification(GEOM, 40, focus_point_cam_mm=FOCUS, rng=rng)
    T = _noisy(forward(plan.Q, GEOM, phi), rng, 1e-3, 1e-5)
    res = identify(plan.Q, T, GEOM)
    circle = plan_circle(GEOM, 60, focus_point_cam_mm=FOCUS, center_point_target_mm=[13, 13, 0])
    T_circle = _noisy(forward(circle.Q, GEOM, phi), rng, 1e-3, 1e-5)
    v = validation_errors(T_circle, circle.Q, GEOM, None, res.phi)
    assert v["reduction_pct"]["position"] > 90 and v["reduction_pct"]["orientation"] > 90
    dT, dR = pose_errors(T_circle, T_circle)
    assert dT.max() == 0 and dR.max() == 0


def test_circle_without_tilt_turns_the_start_pose_about_camera_z():
    circle = plan_circle(
        GEOM, 12, focus_point_cam_mm=FOCUS, center_point_target_mm=[13, 13, 0], tilt_amplitude_deg=0.0
    )
    T_nominal = forward(circle.Q, GEOM)
    T0 = T_nominal[0]
    for k, T in enumerate(T_nominal):
        Rz = np.eye(4)
        Rz[:3, :3] = rot_axis_angle(np.array([0, 0, 1.0]), np.radians(30.0 * k))
        np.testing.assert_allclose(T, Rz @ T0, atol=1e-9)
    assert np.allclose(inv_T(inv_T(T0)), T0)


def test_inverse_kinematics_tolerance_is_in_degrees():
    T = forward([0, 0, 0, 10, 20], GEOM)[0]
    T[:3, :3] = rot_axis_angle(np.array([0, 1.0, 0]), np.radians(0.01)) @ T[:3, :3]  # 0.01° of B
    with pytest.raises(UnreachablePose):
        inverse_closed_form(T, GEOM)
    np.testing.assert_allclose(inverse_closed_form(T, GEOM, tol_deg=0.05)[0, 3:], [10, 20], atol=0.02)
