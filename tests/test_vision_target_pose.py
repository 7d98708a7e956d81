"""Target pose: DLT (Eq. 6-7), LM with distortion, the 8 labellings, covariance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import centred_pose, parse_board
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import (
    PlanarLayer,
    RenderEffects,
    charuco_texture,
    checkerboard_texture,
    render,
)
from seeprobe.vision.target_pose import (
    TargetPose,
    board_symmetries,
    dlt_pose,
    estimate_target_pose,
    pose_from_corners,
)

BOARD = parse_board("checkerboard:14x14:2")
CAM = CameraModel.from_focal(2800, (960, 600), dist_coeffs=(-0.05, 0.1, 0.001, -0.001, 0))


def board_pose(rotvec, centre_mm=(0.0, 0.0, 200.0), board=BOARD):
    return centred_pose(board, Rotation.from_rotvec(rotvec).as_matrix(), centre_mm)


def rot_err_deg(Ra, Rb):
    return np.degrees(np.linalg.norm(Rotation.from_matrix(Ra.T @ Rb).as_rotvec()))


def test_dlt_is_exact_on_noiseless_points_planar_and_not():
    rng = np.random.default_rng(0)
    T = board_pose([0.3, -0.2, 1.0])
    X = BOARD.object_points()
    Xc = X @ T[:3, :3].T + T[:3, 3]
    x = Xc[:, :2] / Xc[:, 2:]
    R, t = dlt_pose(X, x)
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-9)
    np.testing.assert_allclose(t, T[:3, 3], atol=1e-7)
    X3 = rng.uniform(-20, 20, (30, 3))
    Xc = X3 @ T[:3, :3].T + T[:3, 3]
    R, t = dlt_pose(X3, Xc[:, :2] / Xc[:, 2:])
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-8)
    np.testing.assert_allclose(t, T[:3, 3], atol=1e-6)


def test_pose_from_exact_corners_with_distortion():
    T = board_pose([0.25, 0.3, -0.6], centre_mm=(3, -2, 200))
    uv = CAM.project(BOARD.object_points(), T)
    p = pose_from_corners(uv, CAM, BOARD, prior=(T[:3, :3], T[:3, 3]))
    assert p.ok and p.labelling == "prior"
    assert rot_err_deg(p.R, T[:3, :3]) < 1e-6
    np.testing.assert_allclose(p.t_mm, T[:3, 3], atol=1e-6)
    assert p.reprojection_rms_px < 1e-6
    np.testing.assert_allclose(p.rvec_deg, np.degrees(Rotation.from_matrix(p.R).as_rotvec()),
                               atol=1e-9)


def test_symmetries_square_and_rectangular():
    for spec, n in (("checkerboard:14x14:2", 8), ("checkerboard:9x6:25", 4)):
        board = parse_board(spec)
        syms = board_symmetries(board)
        assert len(syms) == n
        assert syms[0][0] == "identity"
        X = board.object_points()
        for _, perm, S in syms:
            assert np.isclose(np.linalg.det(S[:3, :3]), 1.0)
            np.testing.assert_allclose(X @ S[:3, :3].T + S[:3, 3], X[perm], atol=1e-9)
            assert sorted(perm.tolist()) == list(range(len(X)))
    charuco = parse_board("charuco:7x5:30:22:DICT_4X4_50")
    assert len(board_symmetries(charuco)) == 1


def test_prior_picks_each_of_the_8_labellings():
    T = board_pose([0.2, -0.1, 0.4])
    uv = CAM.project(BOARD.object_points(), T)
    seen = set()
    for name, _perm, S in board_symmetries(BOARD):
        Tg = T @ np.linalg.inv(S)
        # a prior a few degrees and mm off still picks the right one
        Rp = Rotation.from_rotvec([0.05, -0.03, 0.04]).as_matrix() @ Tg[:3, :3]
        p = pose_from_corners(uv, CAM, BOARD, prior=(Rp, Tg[:3, 3] + [1.0, -2.0, 3.0]))
        assert p.ok and p.labelling == "prior", name
        assert rot_err_deg(p.R, Tg[:3, :3]) < 1e-6, name
        np.testing.assert_allclose(p.t_mm, Tg[:3, 3], atol=1e-6)
        # the corners are relabelled consistently: they reproject onto themselves
        reproj = CAM.project(BOARD.object_points(), p.T_cam_target)
        np.testing.assert_allclose(p.corners_px, reproj, atol=1e-6)
        seen.add(tuple(np.round(np.concatenate([p.R.ravel(), p.t_mm]), 6)))
    assert len(seen) == 8


def test_without_prior_the_labelling_is_ambiguous_and_canonical():
    T = board_pose([0.2, -0.1, 2.0])
    uv = CAM.project(BOARD.object_points(), T)
    answers = []
    for _, perm, _ in board_symmetries(BOARD):
        shuffled = np.empty_like(uv)
        shuffled[perm] = uv  # the same corners handed over in another labelling
        p = pose_from_corners(shuffled, CAM, BOARD)
        assert p.ok and p.labelling == "ambiguous"
        assert p.R[2, 2] > 0  # target z points away from the camera
        answers.append(p)
    # canonical: the same answer whichever labelling the corners came in
    for p in answers[1:]:
        assert rot_err_deg(p.R, answers[0].R) < 1e-6
        np.testing.assert_allclose(p.t_mm, answers[0].t_mm, atol=1e-6)


def test_grid_input_and_bad_corner_sets():
    T = board_pose([0.1, 0.1, 0.1])
    uv = CAM.project(BOARD.object_points(), T)
    p = pose_from_corners(uv.reshape(14, 14, 2).transpose(1, 0, 2), CAM, BOARD)
    assert p.ok
    assert not pose_from_corners(uv[:50], CAM, BOARD).ok
    swapped = uv.copy()
    swapped[[0, 100]] = swapped[[100, 0]]  # two corners mislabelled: the fit exposes it
    bad = pose_from_corners(swapped, CAM, BOARD)
    assert not bad.ok and "reprojection" in bad.error


def test_covariance_matches_monte_carlo_scatter():
    rng = np.random.default_rng(7)
    T = board_pose([0.3, -0.2, 0.5])
    uv = CAM.project(BOARD.object_points(), T)
    sigma = 0.05
    ts, covs = [], []
    for _ in range(150):
        p = pose_from_corners(uv + rng.normal(0, sigma, uv.shape), CAM, BOARD,
                              prior=(T[:3, :3], T[:3, 3]))
        ts.append(np.concatenate([Rotation.from_matrix(p.R).as_rotvec(), p.t_mm]))
        covs.append(p.covariance)
    ts = np.array(ts)
    predicted = np.sqrt(np.diag(np.mean(covs, 0)))
    observed = ts.std(0, ddof=1)
    np.testing.assert_allclose(observed, predicted, rtol=0.25)
    assert p.u_t_mm.shape == (3,) and p.u_rvec_deg.shape == (3,)


def _render(T, noise, seed, board=BOARD, tex=None, cam=CAM):
    tex = tex or checkerboard_texture(board)
    return render(cam, [PlanarLayer(tex, T)], RenderEffects(noise_sigma=noise, supersample=3),
                  rng=np.random.default_rng(seed))


@pytest.mark.parametrize("detector", ["robust", "opencv"])
def test_estimate_on_a_render_is_accurate(detector):
    T = board_pose([0.25, -0.2, 0.7], centre_mm=(2, 1, 200))
    img = _render(T, noise=3.0, seed=1)
    p = estimate_target_pose(img, CAM, BOARD, detector=detector, prior=(T[:3, :3], T[:3, 3]))
    assert p.ok, p.error
    assert p.detector == detector and p.n_corners == 196
    # a small (960 px, 14 px/mm) view: tens of micrometres and arcseconds at most
    assert np.linalg.norm(p.t_mm - T[:3, 3]) < 0.03
    assert rot_err_deg(p.R, T[:3, :3]) * 3600 < 60
    assert p.reprojection_rms_px < 0.1
    # the reported uncertainty is of the size of the actual error
    assert np.all(p.u_t_mm < 0.02) and np.all(p.u_t_mm > 1e-5)
    d = p.to_dict()
    for key in ("ok", "R", "t_mm", "rvec_deg", "reprojection_rms_px", "corners_px",
                "labelling", "error"):
        assert key in d
    assert len(d["corners_px"]) == 196


def test_charuco_has_a_unique_labelling():
    board = parse_board("charuco:8x6:4:3:DICT_4X4_50")
    T = board_pose([0.2, 0.25, 2.8], board=board)
    img = _render(T, noise=2.0, seed=3, board=board, tex=charuco_texture(board))
    p = estimate_target_pose(img, CAM, board)
    assert p.ok, p.error
    assert p.labelling == "unique" and p.detector == "charuco"
    assert np.linalg.norm(p.t_mm - T[:3, 3]) < 0.05
    assert rot_err_deg(p.R, T[:3, :3]) < 0.05


def test_failures_are_results_not_exceptions():
    blank = np.zeros((600, 960), np.uint8)
    for detector in ("robust", "opencv"):
        p = estimate_target_pose(blank, CAM, BOARD, detector=detector)
        assert isinstance(p, TargetPose) and not p.ok and p.error
        assert p.to_dict()["R"] is None
    wrong_size = np.zeros((480, 640), np.uint8)
    p = estimate_target_pose(wrong_size, CAM, BOARD)
    assert not p.ok and "camera model" in p.error
    with pytest.raises(ValueError):
        estimate_target_pose(blank, CAM, BOARD, detector="nope")


@pytest.mark.parametrize("detector", ["robust", "opencv"])
def test_rectangular_board_four_labellings(detector):
    board = parse_board("checkerboard:9x6:3")
    T = board_pose([0.2, -0.15, 2.2], board=board)
    img = _render(T, noise=2.0, seed=4, board=board)
    p = estimate_target_pose(img, CAM, board, detector=detector, prior=(T[:3, :3], T[:3, 3]))
    assert p.ok, p.error
    assert p.labelling == "prior" and p.n_corners == 54
    assert rot_err_deg(p.R, T[:3, :3]) < 0.05
    assert np.linalg.norm(p.t_mm - T[:3, 3]) < 0.05
    free = estimate_target_pose(img, CAM, board, detector=detector)
    assert free.ok and free.labelling == "ambiguous"
    # the guess is one of the 4 poses that fit: T S^-1 for a symmetry S of the rectangle
    fits = [T @ np.linalg.inv(S) for _, _, S in board_symmetries(board)]
    assert min(rot_err_deg(free.R, F[:3, :3]) for F in fits) < 0.05
