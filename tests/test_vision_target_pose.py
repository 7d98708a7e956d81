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
    spread_board_poses,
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


def test_dlt_is_exact_on_noiseless_points():
    T = board_pose([0.3, -0.2, 1.0])
    X = BOARD.object_points()
    Xc = X @ T[:3, :3].T + T[:3, 3]
    x = Xc[:, :2] / Xc[:, 2:]
    R, t = dlt_pose(X, x)
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-9)
    np.testing.assert_allclose(t, T[:3, 3], atol=1e-7)
    with pytest.raises(ValueError, match="z = 0"):
        dlt_pose(X + [0.0, 0.0, 1.0], x)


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
    # SB's corner bias is declared as not in u (the render coverage test below shows it)
    assert any("findChessboardCornersSB" in m for m in p.not_included) == (detector == "opencv")
    d = p.to_dict()
    for key in ("ok", "R", "t_mm", "rvec_deg", "reprojection_rms_px", "corners_px",
                "labelling", "error"):
        assert key in d
    assert len(d["corners_px"]) == 196


def _random_u_draws(poses=8, draws=5, noise=8.0, seed=5):
    """Renders with known truth (a 9x6 board at ~30 px squares, 480x360 px, f 533 px, k1 -0.28,
    tilts 10-45°): each pose
    rendered once, then ``draws`` noise realisations (sigma ``noise`` grey levels) through
    ``estimate_target_pose`` with both detectors. Per detector: for every found pose the error
    of ``[rotvec_rad, t_mm]`` against the truth and the stated random std (N, 6) each."""
    board = parse_board("checkerboard:9x6:25")
    cam = CameraModel.from_focal(533.0, (480, 360), dist_coeffs=(-0.28, 0.03, 0, 0, 0.14))
    rng = np.random.default_rng(seed)
    tex = checkerboard_texture(board)
    out = {d: [] for d in ("robust", "opencv")}
    for T in spread_board_poses(board, poses, rng, z_mm=(420, 520), spread=(0.1, 0.06)):
        clean = render(cam, [PlanarLayer(tex, T)],
                       RenderEffects(supersample=3, blur_sigma_px=1.0, quantize=False))
        truth = np.r_[Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]]
        per_pose = {d: [] for d in out}
        for _ in range(draws):
            img = np.clip(np.rint(clean + rng.normal(0, noise, clean.shape)), 0, 255).astype(np.uint8)
            for d in out:
                p = estimate_target_pose(img, cam, board, detector=d, prior=(T[:3, :3], T[:3, 3]))
                if p.ok:
                    est = np.r_[Rotation.from_matrix(p.R).as_rotvec(), p.t_mm]
                    per_pose[d].append((est - truth, np.sqrt(np.diag(p.covariance))))
        for d, rows in per_pose.items():
            if len(rows) >= 3:
                out[d].append((np.array([e for e, _ in rows]), np.array([u for _, u in rows])))
    return out


def test_stated_random_pose_u_holds_on_renders_for_both_detectors():
    """The random u of ``pose`` is a posteriori, one code path for both detectors:
    ``s^2 (J^T J)^-1`` with ``s^2`` the view's own residual variance over 2N - 6 degrees of
    freedom (no assumed corner sigma). Against renders with known truth (40 images, 240
    components per detector):

    - robust: the error against the truth within 2u in >= 85 %, median |e|/u 0.5-0.9
      (Gaussian 0.67; measured 0.74, a u 2x too small gives 1.48, 2x too large 0.37), and its
      random part -- the scatter over the noise draws about each pose's mean -- over the
      stated u at RMS 0.7-1.3 (1.03; 2x off: 2.07 / 0.52);
    - opencv (findChessboardCornersSB + ACCURACY): that scatter over u at RMS 0.4-1.0 (0.63,
      conservative: SB's residuals carry a per-corner pattern the draws do not move; 2x off:
      1.26 / 0.32). Its error against the truth is not covered: SB's corners are biased on
      these renders (distance ~2 random u too long, benchmarks/results/pose_random_u.json),
      a systematic error no residual shows and the random u does not claim.
    """
    res = _random_u_draws()
    rob = res["robust"]
    z = np.abs(np.concatenate([e / u for e, u in rob]))
    assert np.mean(z <= 2) >= 0.85
    assert 0.5 <= np.median(z) <= 0.9
    for d, (lo, hi) in (("robust", (0.7, 1.3)), ("opencv", (0.4, 1.0))):
        rows = res[d]
        assert sum(len(e) for e, _ in rows) >= 36, d
        dev = np.concatenate([(e - e.mean(0)) * np.sqrt(len(e) / (len(e) - 1)) / u for e, u in rows])
        assert lo <= np.sqrt(np.mean(dev**2)) <= hi, d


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


def test_declared_print_scale_covers_the_distance_error_of_a_misprinted_board():
    """A board printed 1 + s too large (s ~ N(0, scale_std)) at T is measured at t / (1 + s):
    the stated u of the distance holds that error (exact corners: the only error)."""
    scale_std = 2e-3
    rng = np.random.default_rng(11)
    z = []
    for _ in range(300):
        s = rng.normal(0.0, scale_std)
        T = board_pose(rng.normal(0, 0.3, 3), centre_mm=(*rng.uniform(-10, 10, 2), 200))
        uv = CAM.project(BOARD.object_points() * (1 + s), T)
        p = pose_from_corners(uv, CAM, BOARD, prior=(T[:3, :3], T[:3, 3]), scale_std=scale_std)
        d, d_true = np.linalg.norm(p.t_mm), np.linalg.norm(T[:3, 3])
        t_hat = p.t_mm / d
        u_d = np.sqrt(t_hat @ p.covariance_combined[3:, 3:] @ t_hat)
        z.append((d - d_true) / u_d)
    z = np.abs(z)
    assert 0.85 < np.sqrt(np.mean(z**2)) < 1.15  # a 2x wrong u fails
    assert 0.92 < np.mean(z <= 2) < 0.98
    assert not any("print scale" in n for n in p.not_included)
    assert any("print scale" in n for n in pose_from_corners(uv, CAM, BOARD).not_included)
