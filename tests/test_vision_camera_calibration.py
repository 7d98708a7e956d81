"""Camera calibration on synthetic views (known truth) and the real webcam set."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from seeprobe.api import calibrate_camera
from seeprobe.vision.boards import parse_board
from seeprobe.vision.calibration import (
    BoardView,
    Rejection,
    calibrate_views,
    detect_board,
    distortion_effect_px,
    intrinsics_covariance,
)
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import (
    PlanarLayer,
    RenderEffects,
    charuco_texture,
    checkerboard_texture,
    render,
    spread_board_poses,
    webcam_response,
)

TRUTH = CameraModel(np.array([[820.0, 0, 331.0], [0, 818.0, 236.0], [0, 0, 1]]),
                    np.array([-0.21, 0.09, 0.0008, -0.0005, 0.0]), (640, 480))


def _views(board, texture, tilts):
    rng = np.random.default_rng(7)
    centre = board.object_points()[:, :2].mean(axis=0)
    views = []
    for k, (ax, ay, az) in enumerate(tilts):
        R = cv2.Rodrigues(np.deg2rad([ax, ay, az]))[0]
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [rng.uniform(-15, 15), rng.uniform(-10, 10), rng.uniform(330, 420)]
        T[:3, 3] -= R @ [centre[0], centre[1], 0.0]
        img = render(TRUTH, [PlanarLayer(texture, T)], RenderEffects(noise_sigma=1.0),
                     rng=rng)
        views.append((f"view{k:02d}", img))
    return views


TILTS = [(25, 0, 0), (-25, 5, 10), (0, 30, -5), (5, -30, 20), (20, 20, 45), (-20, -20, -30),
         (30, -10, 90), (-10, 30, 0), (15, 15, 10), (-30, 0, -15)]


def _k3_warning(w: str) -> bool:
    """The distortion warning names k3 with its value and the joint effect of its group."""
    return "poorly constrained: " in w and "k3 = " in w and "jointly moves" in w


def test_checkerboard_calibration_recovers_the_camera():
    board = parse_board("checkerboard:9x6:20")
    found = [detect_board(img, board, name) for name, img in
             _views(board, checkerboard_texture(board), TILTS)]
    assert all(isinstance(v, BoardView) for v in found)
    result = calibrate_views(found, board=board.spec())
    K = result.camera
    assert result.rms_px < 0.1
    assert K.fx == pytest.approx(820.0, rel=5e-3) and K.fy == pytest.approx(818.0, rel=5e-3)
    assert K.cx == pytest.approx(331.0, abs=2.0) and K.cy == pytest.approx(236.0, abs=2.0)
    assert K.dist_coeffs[0] == pytest.approx(-0.21, abs=0.02)
    assert set(result.std) == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    assert not any("too alike in tilt" in w for w in result.warnings)
    # The reported standard deviations explain the actual errors.
    for key, true in (("fx", 820.0), ("fy", 818.0), ("cx", 331.0), ("cy", 236.0)):
        assert abs(getattr(K, key) - true) < 4 * result.std[key] + 1e-9, key
    # Boards kept near the image centre leave k2/k3 loose: the warning says so.
    assert any(_k3_warning(w) for w in result.warnings)
    doc = result.to_dict()
    assert doc["images_used"] == 10 and len(doc["per_view_rms_px"]) == 10


def test_charuco_calibration_and_rejections():
    board = parse_board("charuco:8x6:18:13:DICT_4X4_50")
    views = _views(board, charuco_texture(board), TILTS[:8])
    found = [detect_board(img, board, name) for name, img in views]
    found.append(detect_board(np.full((480, 640), 200, np.uint8), board, "blank.png"))
    views_ok = [v for v in found if isinstance(v, BoardView)]
    rejected = [v for v in found if isinstance(v, Rejection)]
    assert len(views_ok) == 8 and rejected[0].reason.startswith("blank")
    result = calibrate_views(views_ok, rejected=rejected)
    assert result.camera.fx == pytest.approx(820.0, rel=1e-2)
    assert result.to_dict()["images_rejected"] == [{"image": "blank.png",
                                                    "reason": "blank image (no contrast)"}]


def test_views_too_alike_in_tilt_warn():
    board = parse_board("checkerboard:9x6:20")
    flat = [(2, 1, a) for a in (0, 20, 40, 60, 80)]
    found = [detect_board(img, board, name) for name, img in
             _views(board, checkerboard_texture(board), flat)]
    result = calibrate_views(found)
    assert any("too alike in tilt" in w for w in result.warnings)
    assert any("only 5 views" in w for w in result.warnings)


def test_too_few_views_is_an_error():
    with pytest.raises(ValueError, match="at least 3 usable views"):
        calibrate_views([], rejected=[Rejection("a.png", "cannot be read as an image")])


def test_webcam_set_agrees_with_opencv_and_warns_about_k3(webcam_dir):
    board = parse_board("checkerboard:7x7:25")
    images = sorted(webcam_dir.glob("*.jpg"))
    result = calibrate_camera(images, board.spec(), workers=1)
    assert result.images_used == 19 and not result.images_rejected
    # The same corners through the plain OpenCV call.
    views = [detect_board(p, board) for p in images]
    rms_cv, K_cv, d_cv, _, _ = cv2.calibrateCamera(
        [v.object_points.astype(np.float32) for v in views],
        [v.image_points.astype(np.float32) for v in views], (640, 480), None, None)
    assert abs(result.rms_px - rms_cv) < 0.02
    assert result.camera.fx == pytest.approx(K_cv[0, 0], rel=1e-3)
    k3, s3 = result.camera.dist_coeffs[4], result.std["k3"]
    assert k3 == pytest.approx(3.3, abs=0.5) and s3 == pytest.approx(1.1, abs=0.3)
    # k3 sits at ~3 std from zero here (3.29 +- 1.09 with the window-scaled pre-blur, 2.9-3.0
    # std before): the warning follows the rule (within 3 std while its group moves the
    # corner > 0.5 px), and the group's joint effect is large either way
    names, cov = result.camera.intrinsics_covariance()
    assert distortion_effect_px(result.camera, names, cov, ("k1", "k2", "k3")) > 0.5
    assert any(_k3_warning(w) for w in result.warnings) == (abs(k3) < 3 * s3)
    assert any("principal point cx" in w for w in result.warnings)
    # Fixing k3 removes that warning.
    fixed = calibrate_camera(images, board.spec(), fix_k3=True, workers=1)
    assert fixed.camera.dist_coeffs[4] == 0.0
    assert not any("k3" in w for w in fixed.warnings)


def _synthetic_views(board, n=10, noise_px=0.1, seed=3, tilt_deg=35.0):
    """Exact projections of the board (plus Gaussian pixel noise): BoardViews with truth."""
    rng = np.random.default_rng(seed)
    views = []
    for k in range(n):
        axis = rng.normal(size=3)
        axis[2] = 0.2 * axis[2]
        R = cv2.Rodrigues(np.radians(tilt_deg * rng.uniform(0.3, 1)) * axis / np.linalg.norm(axis))[0]
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [rng.uniform(-40, 40), rng.uniform(-30, 30), rng.uniform(330, 420)]
        T[:3, 3] -= R @ np.r_[board.object_points()[:, :2].mean(axis=0), 0.0]
        px = TRUTH.project(board.object_points(), T) + rng.normal(0, noise_px, (board.n_corners, 2))
        views.append(BoardView(f"v{k}", (640, 480), px, board.object_points(), "synthetic"))
    return views


def test_calibration_iterates_to_convergence_or_warns_with_the_step():
    board = parse_board("checkerboard:9x6:20")
    views = _synthetic_views(board)
    result = calibrate_views(views)
    assert result.converged and result.to_dict()["converged"] is True
    assert not any("did not converge" in w for w in result.warnings)
    # the same fit with one long OpenCV run: the restarts changed nothing but the cap
    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    rms, K, *_ = cv2.calibrateCamera(obj, img, (640, 480), None, None,
                                     criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                               20000, 1e-15))
    assert result.camera.fx == pytest.approx(K[0, 0], abs=1e-3 * result.std["fx"] + 1e-6)
    # capped far too early: the result says so, with the size of the last step
    capped = calibrate_views(views, max_iterations=2)
    assert not capped.converged
    msg = next(w for w in capped.warnings if "did not converge" in w)
    assert "in 4 iterations" in msg and " std)" in msg  # 2, then 2 that measure the step


def test_joint_distortion_effect_matches_monte_carlo():
    """The joint effect of k1 k2 k3 is the std of the corner shift they cause together."""
    board = parse_board("checkerboard:9x6:20")
    views = _synthetic_views(board, noise_px=0.3)
    result = calibrate_views(views)
    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    _, _, _, rvecs, tvecs = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    cam = result.camera
    names, cov = intrinsics_covariance(cam, obj, img, rvecs, tvecs)
    # its diagonal is OpenCV's std
    for k in ("fx", "k1", "k3"):
        assert np.sqrt(cov[names.index(k), names.index(k)]) == pytest.approx(result.std[k], rel=0.05)
    group = ["k1", "k2", "k3"]
    joint = distortion_effect_px(cam, names, cov, group)
    alone = distortion_effect_px(cam, names, cov, ["k3"])
    idx = [names.index(k) for k in group]
    rng = np.random.default_rng(0)
    draws = rng.multivariate_normal(np.zeros(3), cov[np.ix_(idx, idx)], size=4000)
    w, h = cam.image_size
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], float)
    xy = cam.undistort_points(corners)
    worst = 0.0
    base = cam.distort_normalized(xy)
    shifts = []
    for d in draws[:400]:
        dist = cam.dist_coeffs.copy()
        dist[[0, 1, 4]] += d
        shifted = CameraModel(cam.camera_matrix, dist, cam.image_size).distort_normalized(xy)
        shifts.append(shifted - base)
    shifts = np.array(shifts)  # (draws, corners, 2)
    for c in range(4):
        worst = max(worst, np.sqrt(np.linalg.eigvalsh(np.cov(shifts[:, c].T)).max()))
    assert joint == pytest.approx(worst, rel=0.15)
    # k1, k2 and k3 are strongly anti-correlated: together they move the corner far less
    assert joint < 0.7 * alone


# -- the real-like 9x6 webcam case of issue #14 (rendered, with truth) -----------------------
WEBCAM_CAM = CameraModel.from_focal(533.0, (640, 480), dist_coeffs=(-0.28, 0.03, 0, 0, 0.14))


def _webcam_like_views(picks=(1, 3, 5), outer_squares=(1.0, 1.0)):
    """9x6 board, ~25-30 px squares, strong barrel distortion, tilts to 45°, boards out to
    the image corners, blooming, gamma, JPEG (benchmarks/detector_real_like.py's set)."""
    board = parse_board("checkerboard:9x6:25")
    poses = spread_board_poses(board, 12, np.random.default_rng(14), z_mm=(380.0, 520.0))
    rng = np.random.default_rng(1)
    tex = checkerboard_texture(board, outer_squares=outer_squares)
    out = []
    for k in picks:
        img = render(WEBCAM_CAM, [PlanarLayer(tex, poses[k])],
                     RenderEffects(supersample=3, blur_sigma_px=1.0), rng=rng)
        out.append((webcam_response(img, rng), WEBCAM_CAM.project(board.object_points(), poses[k])))
    return board, out


def _errors(corners, truth):
    D = np.linalg.norm(corners[:, None] - truth[None], axis=2)
    e = corners[D.argmin(0)] - truth
    centre = truth.mean(0)
    radial = np.sum(e * (truth - centre), 1) / np.linalg.norm(truth - centre, axis=1)
    return float(np.sqrt(np.mean(np.sum(e**2, 1)))), float(np.mean(radial))


def test_webcam_like_renders_corners_are_unbiased_for_both_detectors():
    board, views = _webcam_like_views()
    worst_sb = 0.0
    for gray, truth in views:
        for detector in ("opencv", "robust"):
            v = detect_board(gray, board, detector=detector)
            assert isinstance(v, BoardView), detector
            rms, radial = _errors(v.image_points, truth)
            assert rms < 0.08 and abs(radial) < 0.02, (detector, rms, radial)
        # the case is one where corners go astray: SB (CALIB_CB_ACCURACY) puts them
        # 0.1-0.4 px off, radially outward at the border (issue #14's symptom)
        ok, c = cv2.findChessboardCornersSB(gray, board.pattern_size, cv2.CALIB_CB_ACCURACY)
        worst_sb = max(worst_sb, _errors(c.reshape(-1, 2), truth)[0])
    assert worst_sb > 0.15


def test_small_foreshortened_squares_keep_a_window_that_places_the_corner():
    """~21 px squares with optics blur 1.5 px, one view tilted so that its edges run ~8 px
    clear: 40 % of that is a 3 px half-window, too few pixels across a blurred edge (the
    default's corners 0.45 px off the truth there); the 4 px floor gives 0.14 px."""
    board = parse_board("checkerboard:9x6:25")
    rng = np.random.default_rng(14)
    poses = spread_board_poses(board, 6, rng, z_mm=(530, 730))
    tex = checkerboard_texture(board)
    for T in poses[:-1]:  # the noise draws of the renders before the view that is tested
        webcam_response(render(WEBCAM_CAM, [PlanarLayer(tex, T)],
                               RenderEffects(supersample=3, blur_sigma_px=1.5), rng=rng), rng)
    img = render(WEBCAM_CAM, [PlanarLayer(tex, poses[-1])],
                 RenderEffects(supersample=3, blur_sigma_px=1.5), rng=rng)
    v = detect_board(webcam_response(img, rng), board)
    assert isinstance(v, BoardView)
    rms, _ = _errors(v.image_points, WEBCAM_CAM.project(board.object_points(), poses[-1]))
    assert rms < 0.25


def _outward_px(corners, reference, rows, cols):
    """Mean offset (px) of the first and last columns' corners along their rows, off the board."""
    D = np.linalg.norm(corners[:, None] - reference[None], axis=2)
    E = (corners[D.argmin(0)] - reference).reshape(rows, cols, 2)
    G = reference.reshape(rows, cols, 2)
    out = []
    for end, inner in ((0, 1), (-1, -2)):
        u = G[:, end] - G[:, inner]
        out.append(np.sum(E[:, end] * u, 1) / np.linalg.norm(u, axis=1))
    return float(np.mean(out))


def test_outer_squares_cut_short_do_not_pull_the_border_corners_off_the_board():
    """Issue #14's mechanism, rendered: the outer columns of squares cut to half a square
    (as on OpenCV's left*.jpg board). A window that reaches as far as the inner neighbours
    takes in the cut edge, which runs across the line, and pulls the corner outward (robust:
    +0.5 px, cornerSubPix with 11 px windows on the real views: 1-4 px)."""
    board, views = _webcam_like_views(picks=(0, 2, 4), outer_squares=(0.5, 1.0))
    for gray, truth in views:
        for detector in ("opencv", "robust"):
            v = detect_board(gray, board, detector=detector)
            assert isinstance(v, BoardView), detector
            rms, _ = _errors(v.image_points, truth)
            outward = _outward_px(v.image_points, truth, board.rows, board.cols)
            assert rms < 0.08 and abs(outward) < 0.03, (detector, rms, outward)


# -- OpenCV's sample calibration photographs (Debian package opencv-doc) ----------------------
OPENCV_SAMPLES = Path("/usr/share/doc/opencv-doc/examples/data")


def _opencv_sample_grays(names):
    if not (OPENCV_SAMPLES / f"{names[0]}.jpg").exists():
        pytest.skip(f"OpenCV's sample photographs are absent ({OPENCV_SAMPLES}: install the "
                    f"Debian package opencv-doc)")
    return [cv2.imread(str(OPENCV_SAMPLES / f"{n}.jpg"), cv2.IMREAD_GRAYSCALE) for n in names]


def _subpix5(gray, board):
    """OpenCV's recipe with a fixed 5x5 half-window (11x11 px): short enough for the cut
    outer squares of these views at every distance, so it serves as the reference."""
    ok, c = cv2.findChessboardCorners(gray, board.pattern_size,
                                      cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    assert ok
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    return cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), crit).reshape(-1, 2)


def _plain_rms(corner_sets, board):
    obj = [board.object_points().astype(np.float32)] * len(corner_sets)
    img = [np.asarray(c, np.float32).reshape(-1, 1, 2) for c in corner_sets]
    return float(cv2.calibrateCamera(obj, img, (640, 480), None, None)[0])


def test_real_views_with_cut_outer_squares_robust_corners_stay_on_the_board():
    """left*.jpg (9x6, ~30 px squares, k1 -0.28, outer columns cut to half a square): the
    robust corners of the cut columns sat 0.75-1.3 px off the board (calibration RMS 0.39 px
    against 0.20 px from cornerSubPix); now they agree with cornerSubPix to < 0.2 px and
    calibrate within 1.1x of it, the calibrate-camera default within 1.02x."""
    board = parse_board("checkerboard:9x6:25")
    grays = _opencv_sample_grays(["left01", "left03", "left08", "left12"])
    ref, robust, default = [], [], []
    for gray in grays:
        ref.append(_subpix5(gray, board))
        v = detect_board(gray, board, detector="robust")
        assert isinstance(v, BoardView)
        robust.append(v.image_points)
        assert abs(_outward_px(v.image_points, ref[-1], board.rows, board.cols)) < 0.2
        default.append(detect_board(gray, board).image_points)
    rms_ref = _plain_rms(ref, board)
    assert _plain_rms(robust, board) <= 1.1 * rms_ref
    assert _plain_rms(default, board) <= 1.02 * rms_ref


def test_real_views_calibrate_camera_default_window_stops_short_of_the_cut_edge():
    """right02/right05.jpg: the board is close (~50 px squares), so cornerSubPix's window of
    40 % of the neighbours' distance (11 px) reached past the cut outer squares: the first
    column's corners went 1-4 px off the board. The window now stops short of the cut."""
    board = parse_board("checkerboard:9x6:25")
    for gray in _opencv_sample_grays(["right02", "right05"]):
        v = detect_board(gray, board)
        assert isinstance(v, BoardView)
        assert abs(_outward_px(v.image_points, _subpix5(gray, board), board.rows, board.cols)) < 0.2


def test_poorly_conditioned_charuco_set_is_iterated_past_opencvs_cap():
    """6 nearly frontal partial ChArUco views (issue #14): 100 LM iterations stop far from the
    optimum (fx 540 here); iterated to convergence the fit lands on the camera (fx 390)."""
    board = parse_board("charuco:5x7:40:30:DICT_6X6_250")
    truth = CameraModel.from_focal(390.0, (640, 480), dist_coeffs=(-0.28, 0.03, 0, 0, 0.14))
    rng = np.random.default_rng(9)
    views = []
    for k, T in enumerate(spread_board_poses(board, 6, rng, z_mm=(500, 700), max_tilt_deg=15)):
        px = truth.project(board.object_points(), T) + rng.normal(0, 0.2, (board.n_corners, 2))
        inside = (px[:, 0] > 0) & (px[:, 0] < 639) & (px[:, 1] > 0) & (px[:, 1] < 479)
        views.append(BoardView(f"v{k}", (640, 480), px[inside], board.object_points()[inside],
                               "synthetic"))
    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    capped = cv2.calibrateCamera(obj, img, (640, 480), None, None,
                                 criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100,
                                           1e-12))[1]
    result = calibrate_views(views)
    assert result.converged and result.iterations > 200
    assert abs(result.camera.fx - 390.0) < 3 * result.std["fx"]
    assert abs(capped[0, 0] - 390.0) > 10 * result.std["fx"]


# -- OpenCV's real ChArUco tutorial views (sdist of opencv-contrib-python 4.6.0.66, .ci/run) ---
CHARUCO_VIEWS = Path(os.environ.get("SEEPROBE_CHARUCO_VIEWS", Path.home() / ".cache/seeprobe/"
                                    "opencv-contrib-4.6.0/aruco_calibration"))


def test_real_charuco_views_calibrate_at_opencvs_published_rms():
    """img_00..03.jpg, the real views of OpenCV's ChArUco calibration tutorial (5x7 squares
    of 40 mm, 20 mm DICT_6X6_250 markers): OpenCV publishes RMS 0.182 px for them
    (tutorial_camera_charuco.yml). calibrate-camera keeps CharucoDetector's own corners and
    fits at <= 0.195 px (within 7 %); a second cornerSubPix 5x5 on them (its old recipe) fits
    worse, at 0.221 px (issue #14)."""
    images = [CHARUCO_VIEWS / f"img_{k:02d}.jpg" for k in range(4)]
    if not all(p.exists() for p in images):
        pytest.skip(f"OpenCV's ChArUco tutorial views are absent ({CHARUCO_VIEWS}: .ci/run "
                    f"fetches them from the opencv-contrib-python 4.6.0.66 sdist)")
    fs = cv2.FileStorage(str(CHARUCO_VIEWS / "tutorial_camera_charuco.yml"), cv2.FILE_STORAGE_READ)
    published = fs.getNode("avg_reprojection_error").real()
    assert published == pytest.approx(0.182, abs=1e-3)
    board = parse_board("charuco:5x7:40:20:DICT_6X6_250")
    result = calibrate_camera(images, board.spec(), workers=1)
    assert result.images_used == 4 and result.converged
    assert result.rms_px <= 0.195 and result.rms_px <= 1.07 * published
    resub = []
    for v in (detect_board(p, board) for p in images):
        gray = cv2.imread(v.image, cv2.IMREAD_GRAYSCALE)
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
        c = cv2.cornerSubPix(gray, v.image_points.astype(np.float32).reshape(-1, 1, 2), (5, 5),
                             (-1, -1), crit)
        resub.append(BoardView(v.image, v.image_size, c.reshape(-1, 2).astype(np.float64),
                               v.object_points, "CharucoDetector+cornerSubPix5"))
    assert calibrate_views(resub).rms_px > 1.1 * result.rms_px
