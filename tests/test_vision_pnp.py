"""seeprobe's one PnP solver (target_pose.refine_pose_lm) reaches the least-squares
optimum that scipy's Levenberg-Marquardt reaches, in pixels with distortion and in the
normalised coordinates of the map tracker."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import parse_board
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.target_pose import _project, refine_pose_lm

DISTORTED = CameraModel.from_focal(1200.0, (1920, 1200),
                                   dist_coeffs=(-0.2, 0.1, 0.001, -0.001, -0.02))
NORMALISED = CameraModel(np.eye(3), np.zeros(5), None)


def _scipy_optimum(X, uv, camera, x0):
    X = X.reshape(-1, 1, 3)
    sol = least_squares(lambda p: (_project(p, X, camera)[0] - uv).ravel(), x0,
                        jac=lambda p: _project(p, X, camera)[1], method="lm",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400)
    return sol.x


@pytest.mark.parametrize("case", ["checkerboard-px", "sheet-normalised"])
def test_same_optimum_as_scipy_least_squares(case):
    rng = np.random.default_rng(7)
    if case == "checkerboard-px":
        X, camera, noise = parse_board("checkerboard:14x14:2").object_points(), DISTORTED, 0.3
    else:
        xy = np.array([[0, 0], [952, 0], [952, 686], [0, 686]], float)
        X = np.vstack([np.column_stack([c + [[-30, 30], [30, 30], [30, -30], [-30, -30]],
                                        np.zeros(4)]) for c in xy])
        camera, noise = NORMALISED, 2e-5
    for _ in range(25):
        rv = np.array([np.pi, 0, 0]) + rng.normal(0, 0.3, 3)
        t = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(80, 200)])
        if case == "sheet-normalised":
            t = np.array([-476.0, 343.0, 1100.0]) + rng.normal(0, 30, 3)
        uv = cv2.projectPoints(X, rv, t, camera.camera_matrix, camera.dist_coeffs)[0]
        uv = uv.reshape(-1, 2) + rng.normal(0, noise, (len(X), 2))
        rv0, t0 = rv + rng.normal(0, 0.05, 3), t * (1 + rng.normal(0, 0.03, 3))
        r, tt, res, J = refine_pose_lm(X, uv, camera, cv2.Rodrigues(rv0)[0], t0)
        ref = _scipy_optimum(X, uv, camera, np.concatenate([rv0, t0]))
        ref_res = uv - _project(ref, X.reshape(-1, 1, 3), camera)[0]
        # the same minimum: cost equal to rounding, parameters far inside their std
        assert np.sum(res**2) <= np.sum(ref_res**2) * (1 + 1e-9)
        std = np.sqrt(np.diag(np.sum(res**2) / (res.size - 6) * np.linalg.inv(J.T @ J)))
        assert np.abs((tt - ref[3:]) / std[3:]).max() < 1e-4
        # rotation vectors near pi have two spellings: compare the rotations
        turn = Rotation.from_matrix(cv2.Rodrigues(r)[0].T @ cv2.Rodrigues(ref[:3])[0])
        assert np.linalg.norm(turn.as_rotvec()) < 1e-4 * std[:3].min()


def test_converges_from_a_far_start_and_on_exact_data():
    X = parse_board("checkerboard:9x6:25").object_points()
    rv, t = np.array([0.3, -0.4, 0.1]), np.array([-100.0, -60.0, 600.0])
    uv = cv2.projectPoints(X, rv, t, DISTORTED.camera_matrix, DISTORTED.dist_coeffs)[0]
    r, tt, res, _ = refine_pose_lm(X, uv.reshape(-1, 2), DISTORTED,
                                   cv2.Rodrigues(rv + [0.3, -0.2, 0.2])[0], t * [1.3, 0.7, 1.4])
    np.testing.assert_allclose(r, rv, atol=1e-9)
    np.testing.assert_allclose(tt, t, atol=1e-6)
    assert np.abs(res).max() < 1e-8
