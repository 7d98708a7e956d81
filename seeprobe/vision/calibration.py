"""Camera calibration (Zhang) from checkerboard or ChArUco views, with a metrologist's checks.

:func:`detect_board` finds a board's inner corners in one image (a rejection is a reason,
never an exception); :func:`calibrate_views` runs ``cv2.calibrateCameraExtended``
(k1 k2 p1 p2 k3, square pixels not assumed), iterated to convergence, and returns a
:class:`CalibrationResult` with the standard deviations of the intrinsics, the per-view RMS and warnings:

- a distortion parameter whose value is not at least 3 standard deviations from zero, while
  one standard deviation of its group (k1 k2 k3 radial, p1 p2 tangential) moves the image
  corner by more than 0.5 px, is poorly constrained (e.g. k3 of a narrow-angle webcam). The
  movement is the joint one, from the covariance of the group: k3 alone would overstate it
  by the factor its -0.97 correlation with k1 and k2 hides;
- the Levenberg-Marquardt fit stopped before converging (no silent iteration cap: it is
  continued from where it stopped until a round moves no parameter by 1e-3 std);
- the principal point is off the image centre by much more than its standard deviation
  and more than 10 % of the image (or its own std is above 2 % of the image);
- the views are too alike in tilt (all board normals within 15°, or none tilted > 10°),
  which leaves focal length and distance entangled;
- a view's RMS is more than 3x the median (a bad detection or a moved focus);
- fewer than 8 views.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from seeprobe.vision.boards import CharucoSpec, CheckerboardSpec
from seeprobe.vision.camera_model import STD_KEYS, CameraModel, intrinsics_jacobian_columns
from seeprobe.vision.cbdetect import detect_checkerboard, line_reach_px, read_gray

__all__ = ["BoardView", "Rejection", "CalibrationResult", "DETECTORS", "detect_board",
           "calibrate_views", "calibrate_to_convergence",
           "intrinsics_covariance", "distortion_effect_px", "subpix_blur_px",
           "subpix_windows"]


@dataclass(frozen=True, eq=False)
class BoardView:
    """Board corners found in one image: pixels (N, 2) and target-frame points (N, 3)."""

    image: str
    image_size: tuple[int, int]
    image_points: np.ndarray
    object_points: np.ndarray
    detector: str


@dataclass(frozen=True)
class Rejection:
    image: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Result of ``seeprobe calibrate-camera``; ``to_dict`` is its JSON."""

    camera: CameraModel
    rms_px: float
    std: dict[str, float]
    per_view_rms_px: dict[str, float]
    images_used: int
    images_rejected: tuple[Rejection, ...]
    warnings: tuple[str, ...]
    tilt_deg: dict[str, float] = field(default_factory=dict)
    board: str = ""
    flags: tuple[str, ...] = ()
    converged: bool = True
    iterations: int = 0
    detector: str = ""

    def to_dict(self) -> dict[str, Any]:
        camera = self.camera.to_dict()
        return {
            "rms_px": self.rms_px,
            "camera_matrix": camera["camera_matrix"],
            "dist_coeffs": camera["dist_coeffs"],
            "image_size": list(self.camera.image_size),
            "images_used": self.images_used,
            "images_rejected": [r.to_dict() for r in self.images_rejected],
            "std": self.std,
            "per_view_rms_px": self.per_view_rms_px,
            "tilt_deg": self.tilt_deg,
            "warnings": list(self.warnings),
            "board": self.board,
            "flags": list(self.flags),
            "converged": self.converged,
            "iterations": self.iterations,
            "detector": self.detector,
        }


#: Smallest cornerSubPix half-window (px): see :func:`subpix_windows`.
MIN_SUBPIX_WINDOW_PX = 4


def subpix_windows(reach_px: np.ndarray) -> np.ndarray:
    """cornerSubPix half-width of every corner: 40 % of how far its two edge lines run clear,
    ``reach_px`` (N, 2) (:func:`~seeprobe.vision.cbdetect.line_reach_px`), the shorter of
    the two (int, :data:`MIN_SUBPIX_WINDOW_PX`..11 px).

    Inside the board the reach is the nearest neighbour's distance along the rows *and* the
    columns: a tilted board is foreshortened along one grid direction only; a window taken
    from the row spacing alone then reaches the neighbouring corners along the columns,
    whose edges pull the corner (1-2 px on ~20-30 px squares,
    benchmarks/results/detector_real_like.json). At the border the reach is shorter where
    the outer squares are cut short. Below 4 px the window holds
    too few pixels across a blurred edge to place the corner: rendered ~21 px squares (optics
    blur 1.5 px) at fixed half-windows 3/4/5 px: 0.38/0.10/0.06 px; with the floor of 2 the
    default's corners were 0.140 px off, with 4 0.062 px, the cut outer squares 0.096 -> 0.053
    px; the real sets' RMS unchanged (benchmarks/results/calibrate_camera_recipe.json).

    Examples
    --------
    >>> subpix_windows(np.array([[30.0, 12.5], [5.0, 40.0], [np.inf, 50.0]])).tolist()
    [5, 4, 11]
    """
    nearest = np.asarray(reach_px, np.float64).min(axis=-1)
    nearest[~np.isfinite(nearest)] = 20.0
    return np.clip((0.4 * nearest).astype(int), MIN_SUBPIX_WINDOW_PX, 11)


def _corner_subpix(gray: np.ndarray, corners: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """cornerSubPix with a window per corner (one call per distinct window), each on the image
    blurred by :func:`subpix_blur_px` of that window."""
    out = np.asarray(corners, np.float32).reshape(-1, 1, 2).copy()
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    image = np.asarray(gray, np.float32)
    blurred: dict[float, np.ndarray] = {}  # windows up to 7 px share the 0.7 px floor
    for w in np.unique(windows):
        sel = windows == w
        sigma = subpix_blur_px(int(w))
        if sigma not in blurred:
            blurred[sigma] = cv2.GaussianBlur(image, (0, 0), sigma)
        smooth = blurred[sigma]
        out[sel] = cv2.cornerSubPix(smooth, out[sel].copy(), (int(w), int(w)), (-1, -1), crit)
    return out.reshape(-1, 2)


#: Gaussian (px) the image gets before the edge reach is measured and, at least, before
#: cornerSubPix: point-symmetric, so it moves no corner, and it calms JPEG blocking and noise
#: in the gradients (rendered webcam-like views 0.031 -> 0.027 px and 0.150 -> 0.134 px on
#: 30/21 px squares; the real webcam set RMS 0.574 -> 0.569).
SUBPIX_BLUR_PX = 0.7
#: cornerSubPix's pre-blur per px of its half-window: the gradients' (differentiation) scale
#: kept in proportion to the window they are summed over (integration scale), as in a
#: scale-normalised structure tensor, instead of one blur for every window.
SUBPIX_BLUR_PER_WINDOW_PX = 0.1


def subpix_blur_px(window_px: int) -> float:
    """Gaussian sigma (px) of the image cornerSubPix refines in with half-window ``window_px``.

    Examples
    --------
    >>> subpix_blur_px(5), subpix_blur_px(11)
    (0.7, 1.1)
    """
    return max(SUBPIX_BLUR_PX, round(SUBPIX_BLUR_PER_WINDOW_PX * window_px, 6))


#: Corner detectors of :func:`detect_board` for checkerboards (ChArUco: CharucoDetector).
DETECTORS = ("opencv", "robust")


def _opencv_checkerboard(gray: np.ndarray, board: CheckerboardSpec):
    """findChessboardCorners + cornerSubPix (window per corner from its neighbours), else SB."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags)
    if found:
        smooth = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), SUBPIX_BLUR_PX)
        # the window stops short of the next edge across each line: a neighbour's, or at
        # the border the end of an outer square cut short (right02/05.jpg of OpenCV's
        # samples: 1-4 px off the board with 11 px windows on 50 px squares)
        reach = line_reach_px(smooth, corners.reshape(board.rows, board.cols, 2).astype(np.float64))
        windows = subpix_windows(reach)
        return _corner_subpix(gray, corners, windows), "findChessboardCorners+cornerSubPix"
    found, corners = cv2.findChessboardCornersSB(
        gray, board.pattern_size, cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE
        | cv2.CALIB_CB_ACCURACY)
    return (corners.reshape(-1, 2) if found else None), "findChessboardCornersSB"


def _robust_checkerboard(gray: np.ndarray, board: CheckerboardSpec):
    """The noise-robust detector's corners (what ``pose --detector robust`` reports), in
    board order (the detector's grid is rows x cols)."""
    det = detect_checkerboard(gray, board.pattern_size)
    return (det.corners_px.reshape(-1, 2) if det.ok else None), "cbdetect"


def detect_board(image: str | Path | np.ndarray, board: CheckerboardSpec | CharucoSpec,
                 name: str | None = None, detector: str = "opencv") -> BoardView | Rejection:
    """Find the board's inner corners; a :class:`Rejection` with the reason if not.

    ``detector`` picks the checkerboard corners: ``"opencv"`` (findChessboardCorners +
    cornerSubPix, SB as the fallback) or ``"robust"`` (:mod:`seeprobe.vision.cbdetect`).
    ChArUco boards use ``CharucoDetector``, whose own refinement is kept: a second
    cornerSubPix on its corners raises the RMS (benchmarks/results/charuco_refinement.json).
    """
    if detector not in DETECTORS:
        raise ValueError(f"detector must be one of {', '.join(DETECTORS)}, got {detector!r}")
    gray = read_gray(image)
    if name is None:
        name = str(image) if isinstance(image, (str, Path)) else "<array>"
    if gray is None:
        return Rejection(name, "cannot be read as an image")
    if gray.size == 0 or float(cv2.meanStdDev(gray)[1][0, 0]) < 2.0:
        return Rejection(name, "blank image (no contrast)")
    size = (int(gray.shape[1]), int(gray.shape[0]))
    if isinstance(board, CheckerboardSpec):
        find = _robust_checkerboard if detector == "robust" else _opencv_checkerboard
        corners, used = find(gray, board)
        if corners is None:
            return Rejection(name, f"checkerboard {board.cols}x{board.rows} (inner corners) "
                                   f"not found")
        return BoardView(name, size, np.asarray(corners, np.float64), board.object_points(),
                         used)
    corners, ids = board.detect_corners(gray)
    if len(ids) < 6:
        return Rejection(name, f"ChArUco board: {len(ids)} corners found, need at least 6")
    pts = board.object_points()[ids]
    # Collinear corners (one row) cannot constrain a homography.
    if np.linalg.matrix_rank(pts[:, :2] - pts[:, :2].mean(axis=0), tol=1e-6) < 2:
        return Rejection(name, "ChArUco corners found are collinear")
    return BoardView(name, size, corners, pts, "CharucoDetector")


def _tilts(rvecs: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Board normals in the camera frame (N, 3) and their tilts from the optical axis (deg)."""
    normals = np.array([cv2.Rodrigues(np.asarray(r, float))[0][:, 2] for r in rvecs])
    tilt = np.degrees(np.arccos(np.clip(np.abs(normals[:, 2]), 0, 1)))
    return normals, tilt


#: Distortion parameters whose joint effect is judged together.
_GROUPS = (("k1", "k2", "k3"), ("p1", "p2"))


def intrinsics_covariance(camera: CameraModel, object_points, image_points, rvecs, tvecs,
                          fixed: set[str] = frozenset()) -> tuple[tuple[str, ...], np.ndarray]:
    """Covariance of the estimated intrinsics: ``s^2 (J^T J)^-1`` over the intrinsics and
    every view's pose (J from ``cv2.projectPoints``, ``s^2`` the residual variance over
    ``2N - p``), its intrinsic block. Its diagonal is ``calibrateCameraExtended``'s squared
    std; the off-diagonal terms (k1 with k2 and k3 ...) are what the std drop.
    """
    names = tuple(k for k in STD_KEYS if k not in fixed)
    n_int, views = len(names), len(object_points)
    blocks, res = [], []
    for v, (obj, img) in enumerate(zip(object_points, image_points, strict=True)):
        proj, jac = cv2.projectPoints(np.asarray(obj, np.float64).reshape(-1, 1, 3),
                                      np.asarray(rvecs[v], np.float64),
                                      np.asarray(tvecs[v], np.float64), camera.camera_matrix,
                                      camera.dist_coeffs)
        J = np.zeros((jac.shape[0], n_int + 6 * views))
        J[:, :n_int] = intrinsics_jacobian_columns(jac, names)
        J[:, n_int + 6 * v:n_int + 6 * v + 6] = jac[:, :6]
        blocks.append(J)
        res.append(np.asarray(img, np.float64).reshape(-1) - proj.reshape(-1))
    J, r = np.vstack(blocks), np.concatenate(res)
    dof = r.size - J.shape[1]
    if dof <= 0:
        return names, np.full((n_int, n_int), np.nan)
    scale = np.linalg.norm(J, axis=0)  # columns scaled: px per fx vs px per k3 (conditioning)
    scale[scale == 0] = 1.0
    Js = J / scale
    cov = (float(r @ r) / dof * np.linalg.pinv(Js.T @ Js) / np.outer(scale, scale))[:n_int, :n_int]
    return names, (cov + cov.T) / 2


def distortion_effect_px(camera: CameraModel, names: Sequence[str], cov: np.ndarray,
                         group: Sequence[str]) -> float:
    """How far one standard deviation of the parameters ``group`` jointly moves the image
    corners (px): the largest ``sqrt(eig(J C J^T))`` over the four corners, J the pixel
    derivatives there and C the group's block of the covariance ``cov`` (rows ``names``).

    Examples
    --------
    >>> cam = CameraModel.from_focal(500, (640, 480), dist_coeffs=(-0.2, 0, 0, 0, 0))
    >>> round(distortion_effect_px(cam, ("k1",), np.array([[1e-4]]), ("k1",)), 3)
    4.948
    """
    idx = [names.index(k) for k in group if k in names]
    if not idx:
        return 0.0
    w, h = camera.image_size
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], np.float64)
    xy = camera.undistort_points(corners)
    rays = np.column_stack([xy, np.ones(len(xy))]).reshape(-1, 1, 3)
    zero = np.zeros(3)
    jac = cv2.projectPoints(rays, zero, zero, camera.camera_matrix, camera.dist_coeffs)[1]
    J = intrinsics_jacobian_columns(jac, tuple(names[i] for i in idx)).reshape(
        len(corners), 2, len(idx))
    C = np.asarray(cov)[np.ix_(idx, idx)]
    worst = max(float(np.linalg.eigvalsh(Jc @ C @ Jc.T).max()) for Jc in J)
    return math.sqrt(max(worst, 0.0))


def _correlation(cov: np.ndarray, i: int, j: int) -> float:
    return float(cov[i, j] / math.sqrt(max(cov[i, i] * cov[j, j], 1e-300)))


def _distortion_warnings(camera: CameraModel, names: tuple[str, ...], cov: np.ndarray
                         ) -> list[str]:
    """A distortion parameter within 3 std of zero whose group moves the corner > 0.5 px."""
    out = []
    values = dict(zip(("k1", "k2", "p1", "p2", "k3"), camera.dist_coeffs, strict=True))
    hints = {"k3": " (fix it: --fix-k3)", "p1": " (fix p1, p2: --zero-tangent)",
             "p2": " (fix p1, p2: --zero-tangent)"}
    for group in _GROUPS:
        present = [k for k in group if k in names]
        if not present or not np.all(np.isfinite(cov)):
            continue
        joint = distortion_effect_px(camera, names, cov, present)
        sd = {k: math.sqrt(max(cov[names.index(k), names.index(k)], 0.0)) for k in present}
        weak = [k for k in present if sd[k] > 0 and abs(values[k]) < 3 * sd[k]]
        if not weak or joint <= 0.5:
            continue
        vals = ", ".join(f"{k} = {values[k]:.4g} ± {sd[k]:.2g}" for k in weak)
        alone = ", ".join(f"{k} alone {distortion_effect_px(camera, names, cov, [k]):.1f} px"
                          for k in weak)
        pairs = [(a, b) for a, b in itertools.combinations(present, 2) if a in weak or b in weak]
        corr = ", ".join(f"{a}-{b} {_correlation(cov, names.index(a), names.index(b)):+.2f}"
                         for a, b in pairs)
        verb = "is" if len(weak) == 1 else "are"
        out.append(f"{', '.join(weak)} {verb} poorly constrained: {vals} (within 3 std of "
                   f"zero; one std of {', '.join(present)} jointly moves the image corner "
                   f"{joint:.1f} px{' (correlations ' + corr + ')' if corr else ''}; {alone})"
                   f"{hints.get(weak[-1], '')}; add views at 30-45° with the board near the "
                   f"image corners")
    return out


def _warnings(camera: CameraModel, std: dict[str, float], per_view: dict[str, float],
              normals: np.ndarray, tilt: np.ndarray, cov_names: tuple[str, ...],
              cov: np.ndarray) -> list[str]:
    out = _distortion_warnings(camera, cov_names, cov)
    values = dict(zip(STD_KEYS, [camera.fx, camera.fy, camera.cx, camera.cy,
                                 *camera.dist_coeffs], strict=True))
    w, h = camera.image_size
    for key, centre, extent in (("cx", (w - 1) / 2, w), ("cy", (h - 1) / 2, h)):
        v, s = values[key], std.get(key, 0.0)
        off = v - centre
        if s > 0.02 * extent:
            out.append(f"{key} is poorly constrained: {v:.1f} ± {s:.1f} px")
        elif abs(off) > max(3 * s, 0.10 * extent):
            out.append(f"principal point {key} = {v:.1f} ± {s:.1f} px is {abs(off):.0f} px "
                       f"({abs(off) / max(s, 1e-9):.0f} std) from the image centre "
                       f"{centre:.1f}: check the views cover the whole image, or the lens mount")
    if len(normals) >= 2:
        spread = max(math.degrees(math.acos(np.clip(a @ b, -1, 1)))
                     for a, b in itertools.combinations(normals, 2))
        if spread < 15 or tilt.max() < 10:
            out.append(f"views are too alike in tilt (tilts {tilt.min():.0f}-{tilt.max():.0f}°, "
                       f"normals within {spread:.0f}° of each other): focal length and "
                       f"distance are entangled; tilt the board 30-45° about different axes")
    if len(per_view) >= 3:
        med = float(np.median(list(per_view.values())))
        for img, rms in per_view.items():
            if rms > 3 * med and rms > 0.3:
                out.append(f"{img}: view RMS {rms:.2f} px is {rms / med:.1f}x the median "
                           f"{med:.2f} px (bad detection, motion blur or a focus change?)")
    if len(per_view) < 8:
        out.append(f"only {len(per_view)} views: 10-20 varied views give stable intrinsics")
    return out


#: Levenberg-Marquardt iterations per call of ``calibrateCameraExtended``.
ROUND_ITERATIONS = 100
#: Iterations after which a calibration still moving is reported as not converged.
MAX_ITERATIONS = 5000
#: A round that moves no parameter by more than this many std has converged.
CONVERGED_STD = 1e-3


def calibrate_to_convergence(obj, img, size, flags: int, max_iterations: int = MAX_ITERATIONS):
    """``cv2.calibrateCameraExtended`` continued from its own result until a round of
    :data:`ROUND_ITERATIONS` moves no intrinsic by :data:`CONVERGED_STD` std.

    OpenCV stops silently at its iteration count; restarting from the intrinsics it reached
    (``CALIB_USE_INTRINSIC_GUESS``) either leaves them where they are (converged) or moves
    them on. Returns ``(rms, K, dist, rvecs, tvecs, std_int, per_view_rms, converged,
    iterations, step)``, ``step`` the last round's move of each parameter ``(value, in std)``.
    """
    n = max(1, min(ROUND_ITERATIONS, int(max_iterations)))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, n, 1e-12)
    out = cv2.calibrateCameraExtended(obj, img, size, None, None, flags=flags, criteria=crit)
    iterations = n

    def intrinsics(fit):  # fx fy cx cy k1 k2 p1 p2 k3 (STD_KEYS)
        K, dist = fit[1:3]
        return np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], np.ravel(dist)[:5]]

    while True:
        nxt = cv2.calibrateCameraExtended(obj, img, size, out[1].copy(), out[2].copy(),
                                          flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS,
                                          criteria=crit)
        iterations += n
        sd = np.asarray(nxt[5], float).ravel()[:9]
        moved = np.abs(intrinsics(nxt) - intrinsics(out))
        step = {k: (float(m), float(m / s) if s > 0 else 0.0)
                for k, m, s in zip(STD_KEYS, moved, sd, strict=True)}
        out = nxt
        converged = all(v[1] <= CONVERGED_STD for v in step.values())
        if converged or iterations >= max_iterations:
            break
    rms, K, dist, rvecs, tvecs, std_int, _std_ext, per_view = out
    return rms, K, dist, rvecs, tvecs, std_int, per_view, converged, iterations, step


def calibrate_views(views: Sequence[BoardView], *, fix_k3: bool = False,
                    zero_tangent: bool = False, rejected: Sequence[Rejection] = (),
                    board: str = "", max_iterations: int = MAX_ITERATIONS) -> CalibrationResult:
    """Zhang calibration of the views (``cv2.calibrateCameraExtended``), to convergence.

    ``max_iterations`` bounds the Levenberg-Marquardt iterations; a fit still moving there
    is returned with a warning that names the step.

    Raises
    ------
    ValueError
        Fewer than 3 views, or views of different image sizes.
    """
    rejected = list(rejected)
    if views:
        size = views[0].image_size
        keep = []
        for v in views:
            if v.image_size != size:
                rejected.append(Rejection(v.image, f"image is {v.image_size[0]}x"
                                          f"{v.image_size[1]}, the first view is "
                                          f"{size[0]}x{size[1]}"))
            else:
                keep.append(v)
        views = keep
    if len(views) < 3:
        raise ValueError(f"need at least 3 usable views to calibrate, got {len(views)}"
                         + (f" ({len(rejected)} images rejected: {rejected[0].reason}, ...)"
                            if rejected else ""))
    flags, names, fixed = 0, [], set()
    if fix_k3:
        flags |= cv2.CALIB_FIX_K3
        names.append("fix-k3")
        fixed.add("k3")
    if zero_tangent:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
        names.append("zero-tangent")
        fixed |= {"p1", "p2"}
    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32).reshape(-1, 1, 2) for v in views]
    fit = calibrate_to_convergence(obj, img, size, flags, max_iterations=max_iterations)
    rms, K, dist, rvecs, tvecs, std_int, per_view = fit[:7]
    converged, iterations, step = fit[7:]
    std_vals = np.asarray(std_int, float).ravel()[:9]
    std = {k: float(s) for k, s in zip(STD_KEYS, std_vals, strict=True)}
    camera = CameraModel(K, np.asarray(dist, float).ravel()[:5], size, float(rms), std)
    cov_names, cov = intrinsics_covariance(camera, obj, img, rvecs, tvecs, fixed)
    try:  # CAMERA.yaml covariance: (pose and track propagate it)
        camera = dataclasses.replace(camera, covariance=cov, covariance_parameters=cov_names)
    except ValueError:  # degenerate views: no covariance to state (the warnings say why)
        pass
    per_view_rms = {v.image: float(e) for v, e in zip(views, np.ravel(per_view), strict=True)}
    normals, tilt = _tilts(rvecs)
    warnings = _warnings(camera, std, per_view_rms, normals, tilt, cov_names, cov)
    if not converged:
        key = max(step, key=lambda k: step[k][1])
        warnings.insert(0, f"calibration did not converge in {iterations} iterations: the last "
                           f"{min(ROUND_ITERATIONS, max_iterations)} moved {key} by {step[key][0]:.3g} "
                           f"({step[key][1]:.2g} std); the std belong to a point that has "
                           f"not converged (too few or too alike views?)")
    return CalibrationResult(
        camera=camera, rms_px=float(rms), std=std, per_view_rms_px=per_view_rms,
        images_used=len(views), images_rejected=tuple(rejected), warnings=tuple(warnings),
        tilt_deg={v.image: float(t) for v, t in zip(views, tilt, strict=True)},
        board=board, flags=tuple(names), converged=converged, iterations=iterations,
        detector=", ".join(sorted({v.detector for v in views})))

