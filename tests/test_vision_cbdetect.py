"""The noise-robust checkerboard detector (Geiger et al. 2012) on renders and real views."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import centred_pose, parse_board
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.cbdetect import (
    corner_kernels,
    corner_likelihood,
    detect_checkerboard,
    estimate_noise_sigma,
    grow_boards,
    line_reach_px,
    refine_corners_subpixel,
)
from seeprobe.vision.synthetic import PlanarLayer, RenderEffects, checkerboard_texture, render
from seeprobe.vision.target_pose import pose_from_corners

BOARD = parse_board("checkerboard:14x14:2")
CAM = CameraModel.from_focal(2800, (960, 600), dist_coeffs=(-0.05, 0.1, 0, 0, 0))


def board_pose(rotvec, centre_mm=(0.0, 0.0, 200.0), board=BOARD):
    return centred_pose(board, Rotation.from_rotvec(rotvec).as_matrix(), centre_mm)


def render_board(T, noise=0.0, seed=0, cam=CAM, board=BOARD, **effects):
    tex = checkerboard_texture(board)
    fx = RenderEffects(noise_sigma=noise, supersample=3, **effects)
    return render(cam, [PlanarLayer(tex, T)], fx, rng=np.random.default_rng(seed))


def match_truth(grid_px, T, cam=CAM, board=BOARD):
    """Per-corner error of a detected grid against the projected truth, in any labelling."""
    truth = cam.project(board.object_points(), T)
    c = grid_px.reshape(-1, 2)
    D = np.linalg.norm(c[:, None] - truth[None], axis=2)
    return D.min(1), D.argmin(1)


# -- building blocks -----------------------------------------------------------------------
def test_kernels_are_normalised_opposite_sectors():
    for angles in ((0.0, np.pi / 2), (np.pi / 4, -np.pi / 4)):
        a1, a2, b1, b2 = corner_kernels(8, *angles)
        for k in (a1, a2, b1, b2):
            assert k.sum() == pytest.approx(1.0, abs=1e-5)
            assert (k >= 0).all()
        # opposite sectors are point reflections of each other; neighbours are not
        np.testing.assert_allclose(a1, a2[::-1, ::-1], atol=1e-7)
        np.testing.assert_allclose(b1, b2[::-1, ::-1], atol=1e-7)
        assert not np.allclose(a1, b1)
        assert np.count_nonzero(a1 * b1) == 0


def test_likelihood_peaks_at_an_x_junction():
    ys, xs = np.mgrid[0:81, 0:81].astype(np.float32)
    img = (((xs - 40.3) > 0) ^ ((ys - 37.6) > 0)).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    L = corner_likelihood(img)
    y, x = np.unravel_index(np.argmax(L), L.shape)
    assert abs(x - 40.3) <= 1 and abs(y - 37.6) <= 1
    assert L[y, x] > 10 * np.median(L)


@pytest.mark.parametrize("angle_deg", [0.0, 27.0])
def test_gradient_condition_is_unbiased_under_blur_and_noise(angle_deg):
    """Eq. 5 iterated in a point-symmetric window: noise adds no bias, blur removes the
    discretisation bias of the g g^T weights (a few 0.01 px on a sharp sampled edge)."""
    rng = np.random.default_rng(3)
    true = np.array([30.37, 29.81])
    a = np.radians(angle_deg)
    e1, e2 = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a + 0.3), np.cos(a + 0.3)])
    ss = 32  # supersampled ideal junction with non-perpendicular lines, then area-averaged
    ys, xs = np.mgrid[0 : 61 * ss, 0 : 61 * ss].astype(np.float64)
    px, py = (xs + 0.5) / ss - 0.5 - true[0], (ys + 0.5) / ss - 0.5 - true[1]
    s1 = px * -e1[1] + py * e1[0]
    s2 = px * -e2[1] + py * e2[0]
    ideal = ((s1 > 0) ^ (s2 > 0)).astype(np.float32)
    img = cv2.resize(ideal, (61, 61), interpolation=cv2.INTER_AREA)
    errs = []
    for _ in range(40):  # noise, then the detector's 1.5 px pre-blur
        noisy = (img + rng.normal(0, 0.03, img.shape)).astype(np.float32)
        noisy = cv2.GaussianBlur(noisy, (0, 0), 1.5)
        gx = cv2.Sobel(noisy, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
        gy = cv2.Sobel(noisy, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
        start = true + rng.uniform(-1.5, 1.5, 2)
        pts, ok = refine_corners_subpixel(gx, gy, start[None], 10.0,
                                          directions=(e1[None], e2[None]))
        assert ok.all()
        errs.append(pts[0] - true)
    errs = np.array(errs)
    assert np.linalg.norm(errs.mean(0)) < 0.02
    assert np.sqrt(np.mean(np.sum(errs**2, 1))) < 0.06


def test_noise_estimate_tracks_added_noise():
    img = render_board(board_pose([0.1, 0.2, 0.3]), noise=0.0).astype(np.float32) / 255
    rng = np.random.default_rng(0)
    for sigma in (0.02, 0.1):
        noisy = img + rng.normal(0, sigma, img.shape).astype(np.float32)
        assert estimate_noise_sigma(noisy) == pytest.approx(sigma, rel=0.25)


def test_grow_boards_orders_a_perturbed_grid_and_ignores_clutter():
    rng = np.random.default_rng(1)
    j, i = np.mgrid[0:6, 0:9]
    th = 0.4
    Rm = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    grid = np.stack([i, j], -1).reshape(-1, 2) * 30.0 @ Rm.T + 100 + rng.normal(0, 0.3, (54, 2))
    clutter = rng.uniform(0, 600, (15, 2))
    clutter = clutter[np.linalg.norm(clutter[:, None] - grid[None], axis=2).min(1) > 12]
    pts = np.concatenate([clutter, grid])
    perm = rng.permutation(len(pts))
    pts = pts[perm]
    v1 = np.tile(Rm[:, 0], (len(pts), 1))
    v2 = np.tile(Rm[:, 1], (len(pts), 1))
    boards = grow_boards(pts, v1, v2)
    assert boards and sorted(boards[0].shape) == [6, 9]
    P = pts[boards[0]]
    # neighbours in the grid are 30 px apart along both grid axes
    assert np.allclose(np.linalg.norm(np.diff(P, axis=0), axis=-1), 30, atol=2)
    assert np.allclose(np.linalg.norm(np.diff(P, axis=1), axis=-1), 30, atol=2)


def test_grower_does_not_step_over_missing_corners_when_polarity_is_given():
    """A webcam view at sigma 120 lost corners (2,2), (2,4), (3,4) ... of its 7x7 board: from
    the seed (2,3) the nearest candidates along the row are two columns on, and libcbdetect's
    energy grows a grid of every other column (6x3, 60 px steps), which can never complete.
    Checkerboard corners alternate in polarity; corners two apart do not."""
    j, i = np.mgrid[0:7, 0:7]
    P = np.stack([i, j], -1).reshape(-1, 2) * 30.0 + 50
    P += np.random.default_rng(0).normal(0, 0.5, P.shape)
    polarity = ((-1.0) ** (i + j)).ravel()
    keep = np.ones(49, bool)
    keep[[2 * 7 + 2, 2 * 7 + 4, 3 * 7 + 4, 6 * 7 + 1, 3 * 7 + 2]] = False
    order = np.r_[2 * 7 + 3, np.setdiff1d(np.nonzero(keep)[0], [2 * 7 + 3])]  # seed first
    pts, pol = P[order], polarity[order]
    # each corner's own edge directions, with arbitrary signs (the polarity follows them)
    flip = np.random.default_rng(1).choice([-1.0, 1.0], (len(pts), 2))
    v1 = np.array([1.0, 0.0]) * flip[:, :1]
    v2 = np.array([0.0, 1.0]) * flip[:, 1:]
    pol = pol * flip[:, 0] * flip[:, 1]
    swap = np.random.default_rng(2).random(len(pts)) < 0.5
    v1, v2 = np.where(swap[:, None], v2, v1), np.where(swap[:, None], v1, v2)

    def steps(grid):
        G = pts[grid]
        return np.r_[np.linalg.norm(np.diff(G, axis=0), axis=-1).ravel(),
                     np.linalg.norm(np.diff(G, axis=1), axis=-1).ravel()]

    blind = grow_boards(pts, v1, v2)
    assert steps(blind[0]).max() > 55  # the mechanism: a double step
    boards = grow_boards(pts, v1, v2, polarity=pol)
    assert boards and all(steps(b).max() < 33 for b in boards)


# -- the whole detector --------------------------------------------------------------------
@pytest.mark.parametrize("rotvec", [[0.0, 0.0, 0.0], [0.3, -0.25, 0.8], [-0.4, 0.2, 2.5]])
def test_detects_all_corners_of_a_render_in_grid_order(rotvec):
    T = board_pose(rotvec)
    det = detect_checkerboard(render_board(T, noise=2.0), (14, 14))
    assert det.ok, det.error
    assert det.corners_px.shape == (14, 14, 2)
    err, idx = match_truth(det.corners_px, T)
    assert np.sqrt(np.mean(err**2)) < 0.06
    assert err.max() < 0.2
    assert len(set(idx.tolist())) == 196
    # grid order: neighbouring detections are neighbouring board corners
    ij = np.stack([idx % 14, idx // 14], 1).reshape(14, 14, 2)
    steps = np.abs(np.diff(ij, axis=1)).sum(-1)
    assert (steps == 1).all()


def test_heavy_noise_shadow_and_blur_still_found():
    T = board_pose([0.2, 0.1, 0.4])
    img = render_board(T, noise=0.0, blur_sigma_px=1.2).astype(np.float32)
    h, w = img.shape
    yy, xx = np.mgrid[0:h, 0:w]
    s = xx * np.cos(np.radians(40)) + yy * np.sin(np.radians(40))
    img *= 1 - 0.6 * (s - s.min()) / np.ptp(s)
    img += np.random.default_rng(5).normal(0, 60, img.shape)
    det = detect_checkerboard(np.clip(img, 0, 255).astype(np.uint8), (14, 14))
    assert det.ok, det.error
    err, _ = match_truth(det.corners_px, T)
    assert np.median(err) < 0.5


def _shadow_blur_noise(grey, sigma, seed, occlude=None):
    """benchmarks/detector_robustness.py's webcam-like degradation: gain 1 -> 0.4 across the
    image along 40 deg, Gaussian blur 1.2 px, noise ``sigma`` grey levels; ``occlude``: a
    boolean mask painted white first."""
    x = grey.astype(np.float32)
    if occlude is not None:
        x[occlude] = 255.0
    h, w = x.shape
    yy, xx = np.mgrid[0:h, 0:w]
    s = xx * np.cos(np.radians(40)) + yy * np.sin(np.radians(40))
    x = cv2.GaussianBlur(x * (1.0 - 0.6 * (s - s.min()) / np.ptp(s)), (0, 0), 1.2)
    x += np.random.default_rng(seed).normal(0, sigma, x.shape).astype(np.float32)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def tilted_board():
    """The pose and clean render the heavy-noise completion tests degrade (rendered once)."""
    T = board_pose([-0.28, -0.34, -2.74])
    return T, render_board(T)


def test_holes_in_the_candidates_are_filled_by_completion_with_the_right_pose(tilted_board):
    """Shadow + blur + noise sigma 90: a few corners never become candidates, the grower stops
    at them (13x12 here) and the old completion, extrapolating each row from its own three
    noisy corners and refusing a row with more than one weak corner, stopped there too."""
    T, clean = tilted_board
    img = _shadow_blur_noise(clean, 90.0, seed=1)
    det = detect_checkerboard(img, (14, 14))
    assert det.ok, det.error
    assert all(sorted(b) != [14, 14] for b in det.boards_found)  # completion did it
    err, idx = match_truth(det.corners_px, T)
    assert len(set(idx.tolist())) == 196 and np.median(err) < 1.0 and err.max() < 4.0
    ij = np.stack([idx % 14, idx // 14], 1).reshape(14, 14, 2)
    assert (np.abs(np.diff(ij, axis=1)).sum(-1) == 1).all()
    assert (np.abs(np.diff(ij, axis=0)).sum(-1) == 1).all()
    pose = pose_from_corners(det.corners_px, CAM, BOARD, prior=(T[:3, :3], T[:3, 3]))
    assert pose.ok
    angle = np.degrees(Rotation.from_matrix(pose.R.T @ T[:3, :3]).magnitude())
    assert angle < 0.5 and np.linalg.norm(pose.t_mm - T[:3, 3]) < 0.5


@pytest.mark.parametrize("line", [0, 1])
def test_a_hidden_border_row_is_not_completed_under_heavy_noise(line, tilted_board):
    """The last row (or column) of corners under white paper: the grid has 13 lines, and the
    completion must not take the board's border (T-junctions) or the paper for the 14th."""
    T, clean = tilted_board
    truth = CAM.project(BOARD.object_points(), T).reshape(14, 14, 2)
    mid = 0.5 * (np.take(truth, -1, axis=line) + np.take(truth, -2, axis=line))
    normal = np.array([-(mid[-1] - mid[0])[1], (mid[-1] - mid[0])[0]])
    normal *= np.sign(np.dot(np.take(truth, -1, axis=line).mean(0) - mid[0], normal))
    yy, xx = np.mgrid[0:CAM.image_size[1], 0:CAM.image_size[0]]
    hidden = (xx - mid[0, 0]) * normal[0] + (yy - mid[0, 1]) * normal[1] > 0
    det = detect_checkerboard(_shadow_blur_noise(clean, 90.0, 1, hidden), (14, 14))
    assert not det.ok and "partial" in det.error


def test_blank_random_and_partial_images_are_not_found():
    blank = np.full((600, 960), 128, np.uint8)
    det = detect_checkerboard(blank, (14, 14))
    assert not det.ok and "blank" in det.error
    noise = np.random.default_rng(0).integers(0, 256, (600, 960)).astype(np.uint8)
    det = detect_checkerboard(noise, (14, 14))
    assert not det.ok and det.error
    # the board's left part leaves the image: a partial board is said so, never padded
    T = board_pose([0.0, 0.0, 0.0], centre_mm=(-28.0, 0.0, 200.0))
    det = detect_checkerboard(render_board(T), (14, 14))
    assert not det.ok and "partial" in det.error


def test_webcam_views_match_opencv(webcam_dir):
    paths = sorted(webcam_dir.glob("*.jpg"))
    assert len(paths) == 19
    for path in paths[::3]:
        g = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, ref = cv2.findChessboardCornersSB(g, (7, 7), flags=cv2.CALIB_CB_ACCURACY)
        assert found
        det = detect_checkerboard(g, (7, 7))
        assert det.ok, f"{path.name}: {det.error}"
        D = np.linalg.norm(det.corners_px.reshape(-1, 1, 2) - ref.reshape(1, -1, 2), axis=2)
        assert np.median(D.min(1)) < 0.2, path.name
        assert D.min(1).max() < 1.0, path.name


def _cut_board_image(square_px=20, cols=7, rows=5, cut=0.5, noise=0.0, seed=0):
    """Axis-aligned board (cols x rows inner corners) whose outer columns keep ``cut`` of a
    square, drawn at 4x and averaged down (area sampling), on a white margin."""
    s = 4
    q = square_px * s
    x0, y0 = 3 * q, 2 * q
    h, w = (rows + 5) * q, (cols + 7) * q
    yy, xx = np.mgrid[0:h, 0:w]
    i, j = (xx - x0) // q, (yy - y0) // q
    img = np.where((i + j) % 2 == 0, 0.0, 1.0)
    inside = (xx >= x0 + (1 - cut) * q) & (xx < x0 + (cols + 1) * q - (1 - cut) * q) \
        & (yy >= y0) & (yy < y0 + (rows + 1) * q)
    img = np.where(inside, img, 1.0).astype(np.float32)
    img = cv2.resize(img, (w // s, h // s), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    img += np.random.default_rng(seed).normal(0, noise, img.shape).astype(np.float32)
    P = np.stack(np.meshgrid((x0 / s + square_px * np.arange(1, cols + 1)) - 0.5,
                             (y0 / s + square_px * np.arange(1, rows + 1)) - 0.5), -1)
    return img, P.astype(np.float64)


@pytest.mark.parametrize("noise", [0.0, 0.1])
def test_line_reach_finds_where_cut_outer_squares_end(noise):
    """The outer columns keep half a square (10 px): the lines leaving the board along the rows
    run 10 px, every other line a whole square (20 px) -- also from corners 1.5 px off, as the
    final refinement's first pass can leave them under noise."""
    img, P = _cut_board_image(noise=noise)
    blurred = cv2.GaussianBlur(img, (0, 0), 1.5)
    for start in (P, P + np.random.default_rng(1).uniform(-1.5, 1.5, P.shape)):
        reach = line_reach_px(blurred, start).reshape(P.shape[0], P.shape[1], 2)
        along_rows = reach[..., 0]
        # measured from the start given: 1.5 px off along the line, plus the 0.5 px sampling
        assert np.all(np.abs(along_rows[:, [0, -1]] - 10.0) <= 2.0 + 0.5 * (start is not P)), \
            along_rows[:, [0, -1]]
        # a whole square: the neighbours' distance (20 px, +-3 between starts 1.5 px off)
        assert np.all(along_rows[:, 1:-1] > 16.5)
        assert np.all(reach[..., 1] > 16.5)  # the outer rows have whole squares
