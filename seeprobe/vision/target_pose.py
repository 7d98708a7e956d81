"""Pose of a checkerboard (or ChArUco) target from one image: ``T_cam_target``.

The five-axis paper's measurement (seed 000, §3.2):

1. corners -- the noise-robust detector of :mod:`seeprobe.vision.cbdetect` (``"robust"``), or
   OpenCV's ``findChessboardCornersSB`` with ``CALIB_CB_ACCURACY`` (``"opencv"``); ChArUco
   boards always go through ``cv2.aruco.CharucoDetector`` (their ids fix the labelling);
2. **DLT initialisation** (Eq. 6-7): the linear system ``A p = 0`` in the projection matrix
   entries, solved by SVD on Hartley-normalised, undistorted points and decomposed into
   ``R, T``. For a planar target (``Z_b = 0``) the columns of ``p3, p7, p11`` vanish and the
   system is the 9-parameter homography DLT; ``R = [r1 r2 r1 x r2]`` projected onto SO(3);
3. **LM refinement** of the reprojection error in the distorted image (the camera's
   ``k1 k2 p1 p2 k3``), Marquardt-damped Gauss-Newton with the analytic Jacobian of
   ``cv2.projectPoints`` (:func:`refine_pose_lm`; the optimum of
   ``scipy.optimize.least_squares(method="lm")``);
4. **symmetry** (DESIGN.md): a ``n x n`` checkerboard fits an image in 8 labellings (4 quarter
   turns, each also flipped, which turns z around), a ``m x n`` one in 4. All of them have the
   same reprojection error; the poses differ by a fixed symmetry ``S`` of the target,
   ``T_cam_target' = T_cam_target S^-1``. A prior pose picks the nearest; without one a
   canonical labelling (target z away from the camera, target x closest to image +u) is
   returned with ``labelling = "ambiguous"``;
5. **uncertainty** on ``[rotvec_rad(3), t_mm(3)]``: the random part ``s^2 (J^T J)^-1`` with
   ``s^2`` the residual variance (2N - 6 degrees of freedom; the ``u_`` of the store), and the
   systematic part ``G C G^T`` from the camera's intrinsics covariance ``C`` (CAMERA.yaml
   ``covariance:`` or ``std:``), ``G = -(J^T J)^-1 J^T J_K`` the sensitivity of the
   least-squares pose to the intrinsics (implicit-function theorem on the normal equations,
   ``J_K`` from ``cv2.projectPoints``), plus the target's print scale when declared (``t``
   scales with it); common to every image of that camera and target (the ``us_`` of the
   store). An undeclared print scale is listed under ``not_included``.

:func:`refine_pose_lm` is the one PnP solver of seeprobe (the ArUco map tracker and,
through :func:`pose_from_corners`, the five-axis sensors call it; a camera
``CameraModel(eye(3), zeros)`` takes normalised image coordinates).

Frames follow DESIGN.md: ``R, t_mm`` map target coordinates (mm, corner (i, j) at
``(i pitch, j pitch, 0)``) into the camera frame (OpenCV: x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import CharucoSpec, CheckerboardSpec, parse_board
from seeprobe.vision.camera_model import CameraModel, intrinsics_jacobian_columns
from seeprobe.vision.cbdetect import detect_checkerboard, to_gray01

__all__ = [
    "TargetPose",
    "DETECTORS",
    "MAX_RMS_PX",
    "board_symmetries",
    "dlt_pose",
    "estimate_target_pose",
    "pose_from_corners",
    "refine_pose_lm",
    "systematic_pose_covariance",
]

DETECTORS = ("robust", "opencv")
#: A pose whose corner RMS reprojection error exceeds this is reported as not found: the
#: corners cannot all be the board's (a guessed pose is worse than none).
MAX_RMS_PX = 2.0
#: Listed under ``not_included`` for ``detector="opencv"``: SB's corners are biased (renders with
#: known truth: board distance +2.5 random u on average, 0.5-6.6 per pose, while the robust
#: detector's is -0.6; real photographs: the two disagree by up to 6.9 random u).
SB_BIAS_NOTE = ("corner bias of findChessboardCornersSB (CALIB_CB_ACCURACY): on renders the "
                "board comes out 0.5-6.6 random u too far (benchmarks/results/pose_random_u.json)")


@dataclass(frozen=True, eq=False)
class TargetPose:
    """One target-pose measurement.

    Attributes
    ----------
    ok : bool
        A pose was measured.
    R : ndarray (3, 3) or None
        Rotation of ``T_cam_target``.
    t_mm : ndarray (3,) or None
        Translation of ``T_cam_target`` (target origin in the camera frame), mm.
    rvec_deg : ndarray (3,) or None
        Rotation vector of ``R`` in degrees.
    reprojection_rms_px : float or None
        RMS over corners of the reprojection error (Euclidean, px).
    corners_px : ndarray (N, 2) or None
        Detected corners in board order (flat index ``j * cols + i``) for the chosen labelling.
    labelling : str or None
        ``"prior"`` (chosen nearest the prior), ``"ambiguous"`` (symmetric board, no prior:
        a canonical choice among equally good ones) or ``"unique"`` (the board fixes it).
    error : str or None
        Why no pose was measured.
    covariance : ndarray (6, 6) or None
        Random part, on ``[rotvec_rad(3), t_mm(3)]`` (perturbation of the rotation vector of
        ``R``), from the reprojection residuals.
    covariance_systematic : ndarray (6, 6) or None
        Systematic part (camera intrinsics, target print scale), same parameters.
    not_included : tuple of str
        Systematic sources not in ``covariance_systematic`` (none declared).
    detector : str
        ``"robust"``, ``"opencv"`` or ``"charuco"``.
    n_corners : int
        Corners used.
    prior_rotation_deg, prior_translation_mm : float or None
        Distance of the chosen labelling from the prior (a large value flags a bad prior).
    """

    ok: bool
    R: np.ndarray | None = None
    t_mm: np.ndarray | None = None
    rvec_deg: np.ndarray | None = None
    reprojection_rms_px: float | None = None
    corners_px: np.ndarray | None = None
    labelling: str | None = None
    error: str | None = None
    covariance: np.ndarray | None = None
    detector: str = "robust"
    n_corners: int = 0
    prior_rotation_deg: float | None = None
    prior_translation_mm: float | None = None
    covariance_systematic: np.ndarray | None = None
    not_included: tuple[str, ...] = ()

    @property
    def covariance_combined(self) -> np.ndarray | None:
        """Random plus systematic covariance (None when not ok)."""
        if self.covariance is None or self.covariance_systematic is None:
            return self.covariance
        return self.covariance + self.covariance_systematic

    @property
    def T_cam_target(self) -> np.ndarray | None:
        """4x4 homogeneous ``T_cam_target`` (None when not ok)."""
        if not self.ok:
            return None
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t_mm
        return T

    @property
    def u_t_mm(self) -> np.ndarray | None:
        """Combined standard uncertainty of ``t_mm`` (random and systematic), mm."""
        return _u(self.covariance_combined, 3, 6)

    @property
    def u_rvec_deg(self) -> np.ndarray | None:
        """Combined standard uncertainty of the rotation (rotation-vector components), deg."""
        return _deg(_u(self.covariance_combined, 0, 3))

    def to_dict(self) -> dict:
        """The JSON document of ``seeprobe pose`` for one image (without ``"image"``)."""
        def arr(a):
            return None if a is None else np.asarray(a, float).tolist()

        return {
            "ok": self.ok,
            "R": arr(self.R),
            "t_mm": arr(self.t_mm),
            "rvec_deg": arr(self.rvec_deg),
            "reprojection_rms_px": self.reprojection_rms_px,
            "corners_px": arr(self.corners_px),
            "labelling": self.labelling,
            "error": self.error,
            "detector": self.detector,
            "n_corners": self.n_corners,
            "u_t_mm": arr(self.u_t_mm),
            "u_random_t_mm": arr(_u(self.covariance, 3, 6)),
            "u_systematic_t_mm": arr(_u(self.covariance_systematic, 3, 6)),
            "u_rvec_deg": arr(self.u_rvec_deg),
            "u_random_rvec_deg": arr(_deg(_u(self.covariance, 0, 3))),
            "u_systematic_rvec_deg": arr(_deg(_u(self.covariance_systematic, 0, 3))),
            "covariance_rotvec_rad_t_mm": arr(self.covariance_combined),
            "not_included": list(self.not_included),
            "prior_rotation_deg": self.prior_rotation_deg,
            "prior_translation_mm": self.prior_translation_mm,
        }


def _u(cov: np.ndarray | None, i: int, j: int) -> np.ndarray | None:
    return None if cov is None else np.sqrt(np.maximum(np.diag(cov)[i:j], 0.0))


def _deg(u: np.ndarray | None) -> np.ndarray | None:
    return None if u is None else np.degrees(u)


def _failed(error: str, detector: str, n_corners: int = 0) -> TargetPose:
    return TargetPose(ok=False, error=error, detector=detector, n_corners=n_corners)


# ----------------------------------------------------------------------------------------
# DLT (Eq. 6-7)
# ----------------------------------------------------------------------------------------
def _hartley(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Similarity that moves ``pts`` (N, d) to zero mean and RMS distance sqrt(d)."""
    d = pts.shape[1]
    mean = pts.mean(0)
    scale = np.sqrt(d) / max(np.sqrt(np.mean(np.sum((pts - mean) ** 2, 1))), 1e-12)
    T = np.eye(d + 1)
    T[:d, :d] *= scale
    T[:d, d] = -scale * mean
    return T, (pts - mean) * scale


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def dlt_pose(object_points: np.ndarray, normalized_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pose from the direct linear transformation of Eq. 6-7, in its planar form.

    Parameters
    ----------
    object_points : ndarray (N, 3)
        Target points (mm) with ``z = 0`` (a board), N >= 4.
    normalized_points : ndarray (N, 2)
        Undistorted image points in normalised camera coordinates (``K^-1 [u v 1]``).

    Returns
    -------
    R : ndarray (3, 3)
    t : ndarray (3,)
        ``T_cam_target`` with the target in front of the camera.
    """
    X = np.asarray(object_points, np.float64)
    if not np.allclose(X[:, 2], 0.0):
        raise ValueError("DLT: the target points must lie in its plane z = 0")
    Tx, xn = _hartley(np.asarray(normalized_points, np.float64))
    TX, Xn = _hartley(X[:, :2])
    M = np.column_stack([Xn, np.ones(len(Xn))])  # (X_b, Y_b, 1): Z_b = 0 drops p3, p7, p11
    n, k = M.shape
    A = np.zeros((2 * n, 3 * k))
    A[0::2, :k] = M
    A[0::2, 2 * k :] = -xn[:, :1] * M
    A[1::2, k : 2 * k] = M
    A[1::2, 2 * k :] = -xn[:, 1:] * M
    _, _, Vt = np.linalg.svd(A, full_matrices=False)  # only V is needed; U would be 2N x 2N
    h1, h2, h3 = (np.linalg.inv(Tx) @ Vt[-1].reshape(3, k) @ TX).T  # de-normalised
    lam = 2.0 / (np.linalg.norm(h1) + np.linalg.norm(h2))
    if h3[2] * lam < 0:
        lam = -lam
    r1, r2 = lam * h1, lam * h2
    return _nearest_rotation(np.column_stack([r1, r2, np.cross(r1, r2)])), lam * h3


# ----------------------------------------------------------------------------------------
# LM refinement
# ----------------------------------------------------------------------------------------
def _project(params: np.ndarray, X: np.ndarray, camera: CameraModel, full: bool = False):
    img, jac = cv2.projectPoints(X, params[:3].reshape(3, 1), params[3:].reshape(3, 1),
                                 camera.camera_matrix, camera.dist_coeffs)
    return img.reshape(-1, 2), (jac if full else jac[:, :6])


def refine_pose_lm(
    object_points: np.ndarray,
    image_points_px: np.ndarray,
    camera: CameraModel,
    R0: np.ndarray,
    t0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Minimise the reprojection error (with distortion) by Levenberg-Marquardt.

    Marquardt-scaled damped Gauss-Newton steps on the 6x6 normal equations, with the
    analytic Jacobian of ``cv2.projectPoints``, until the next step would lower the cost by
    less than 1e-14 of it (or move the parameters by 1e-12 of their norm): the optimum
    ``scipy.optimize.least_squares(method="lm")`` reaches at ``xtol=1e-14`` (the tests
    compare them) in half the projections and without scipy's per-call set-up (which was
    most of the map tracker's PnP time).
    ``cv2.solvePnPRefineLM`` is no substitute: its absolute stopping rule ends early on
    normalised coordinates (poses several times noisier than the optimum).

    Returns
    -------
    rvec : ndarray (3,)
        Rotation vector (rad) of ``T_cam_target``.
    t : ndarray (3,)
        Translation (mm).
    residuals_px : ndarray (N, 2)
        Observed minus projected.
    jacobian : ndarray (2N, 6)
        Of the projection with respect to ``[rvec, t]`` at the solution.
    """
    X = np.ascontiguousarray(object_points, np.float64).reshape(-1, 1, 3)
    uv = np.asarray(image_points_px, np.float64).reshape(-1, 2)
    p = np.concatenate([cv2.Rodrigues(np.asarray(R0, np.float64))[0].ravel(),
                        np.asarray(t0, np.float64).ravel()])
    proj, J = _project(p, X, camera)
    r = (uv - proj).ravel()
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(200):
        A, g = J.T @ J, J.T @ r
        A.flat[::7] *= 1.0 + lam  # Marquardt: the diagonal scaled up by 1 + lambda
        # Cholesky of the 6x6 normal matrix (cv2.solve: a tenth of np.linalg.solve's call
        # overhead, which dominated at this size); not positive definite = degenerate
        solved, step = cv2.solve(A, g.reshape(6, 1), flags=cv2.DECOMP_CHOLESKY)
        if not solved:
            break
        step = step.ravel()
        # converged: the step would lower the cost by less than 1e-14 of it (the parameters
        # are within ~1e-7 of their standard uncertainty of the optimum; below that the
        # cost's rounding decides), or it moves them by 1e-12 of their norm
        if float(g @ step) <= 1e-14 * cost or float(step @ step) <= 1e-24 * (1e-12 + p @ p):
            break
        trial = p + step
        proj_t, J_t = _project(trial, X, camera)
        r_t = (uv - proj_t).ravel()
        cost_t = float(r_t @ r_t)
        if cost_t <= cost:  # accept; trust the Gauss-Newton model more
            p, proj, J, r, cost = trial, proj_t, J_t, r_t, cost_t
            lam = max(lam * 0.1, 1e-12)
        else:  # reject (also NaN): a shorter, more gradient-like step
            lam *= 10.0
            if lam > 1e12:
                break
    return p[:3].copy(), p[3:].copy(), uv - proj, J


def systematic_pose_covariance(object_points: np.ndarray, camera: CameraModel, R: np.ndarray,
                               t: np.ndarray, scale_std: float = 0.0) -> np.ndarray:
    """Covariance on ``[rotvec_rad, t_mm]`` of a least-squares PnP pose from the camera's
    intrinsics covariance and the target's relative print-scale std.

    ``G = -(J_p^T J_p)^-1 J_p^T J_K`` (the pose follows the intrinsics through the normal
    equations), ``cov = G C_K G^T``; a target printed ``1 + s`` too large is seen at
    ``t (1 + s)``, so scale adds ``scale_std^2 t t^T`` to the translation block. Zero where
    nothing is declared.
    """
    names, C = camera.intrinsics_covariance()
    t = np.asarray(t, np.float64).ravel()
    cov = np.zeros((6, 6))
    if names:
        rvec = cv2.Rodrigues(np.asarray(R, np.float64))[0].ravel()
        X = np.ascontiguousarray(object_points, np.float64).reshape(-1, 1, 3)
        _, jac = _project(np.concatenate([rvec, t]), X, camera, full=True)
        G = -np.linalg.lstsq(jac[:, :6], intrinsics_jacobian_columns(jac, names), rcond=None)[0]
        cov += G @ C @ G.T
    if scale_std > 0:
        cov[3:, 3:] += scale_std**2 * np.outer(t, t)
    return cov


def _covariance(residuals: np.ndarray, J: np.ndarray) -> np.ndarray | None:
    dof = residuals.size - 6
    if dof <= 0:
        return None
    s2 = float(np.sum(residuals**2)) / dof
    try:
        return s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return None


# ----------------------------------------------------------------------------------------
# symmetry
# ----------------------------------------------------------------------------------------
def board_symmetries(board) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The labellings of a checkerboard that fit an image equally well.

    Returns
    -------
    list of (name, perm, S)
        ``perm[k]`` is the board index that corner ``k`` gets under the labelling and ``S``
        the 4x4 rigid symmetry of the target with ``S @ X[k] = X[perm[k]]``; the identity
        first. 8 entries for a square board, 4 otherwise, 1 for boards with markers.
    """
    X = board.object_points()
    ident = ("identity", np.arange(len(X)), np.eye(4))
    if isinstance(board, CharucoSpec):
        return [ident]
    c = board.centre_mm
    out = []
    for flip in (False, True):
        for quarter in range(4):
            a = quarter * np.pi / 2
            A = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
            if flip:  # mirror x -> -x with z reversed: 180 deg about the target y axis
                A = A @ np.diag([-1.0, 1.0, -1.0])
            Y = (X - c) @ A.T + c
            ij = np.rint(Y[:, :2] / board.pitch_mm).astype(int)
            inside = (ij[:, 0] >= 0) & (ij[:, 0] < board.cols) & (ij[:, 1] >= 0) & (ij[:, 1] < board.rows)
            if not inside.all() or not np.allclose(Y[:, :2], ij * board.pitch_mm, atol=1e-9):
                continue
            S = np.eye(4)
            S[:3, :3] = A
            S[:3, 3] = c - A @ c
            name = f"rot{90 * quarter}" + ("-flipped" if flip else "")
            out.append((name, ij[:, 1] * board.cols + ij[:, 0], S))
    out.sort(key=lambda s: s[0] != "rot0")
    out[0] = ("identity", out[0][1], out[0][2])
    return out


def _rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.linalg.norm(Rotation.from_matrix(Ra.T @ Rb).as_rotvec()))


def _as_prior(prior) -> tuple[np.ndarray, np.ndarray]:
    R, t = prior
    R = np.asarray(R, np.float64)
    t = np.asarray(t, np.float64).reshape(3)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.all(np.isfinite(t)):
        raise ValueError("prior must be (R 3x3, t_mm 3) of T_cam_target")
    return _nearest_rotation(R), t


# ----------------------------------------------------------------------------------------
# corners -> pose
# ----------------------------------------------------------------------------------------
def _board_order(corners_px: np.ndarray, board) -> np.ndarray:
    """Corners as (N, 2) in board order from (N, 2) or (rows, cols, 2)."""
    c = np.asarray(corners_px, np.float64)
    if c.ndim == 3:
        if c.shape[:2] == (board.rows, board.cols):
            return c.reshape(-1, 2)
        raise ValueError(f"corner grid {c.shape[1]}x{c.shape[0]} does not match the "
                         f"board's {board.cols}x{board.rows} inner corners")
    c = c.reshape(-1, 2)
    if len(c) != board.n_corners:
        raise ValueError(f"{len(c)} corners for a board of {board.n_corners}")
    return c


def pose_from_corners(
    corners_px: np.ndarray,
    camera: CameraModel,
    board,
    *,
    prior: tuple[np.ndarray, np.ndarray] | None = None,
    ids: np.ndarray | None = None,
    detector: str = "robust",
    max_rms_px: float = MAX_RMS_PX,
    scale_std: float = 0.0,
) -> TargetPose:
    """``T_cam_target`` from detected corners: DLT, LM, labelling, covariance.

    Parameters
    ----------
    corners_px : ndarray
        (N, 2) in board order (flat index ``j * cols + i``) or a grid (rows, cols, 2), in any
        of the board's labellings (the symmetry is resolved here).
    camera : CameraModel
    board : CheckerboardSpec, CharucoSpec or str
    prior : (R, t_mm), optional
        Expected ``T_cam_target``: picks the labelling nearest to it.
    ids : ndarray (N,), optional
        Board corner indices of ``corners_px`` (ChArUco, partial views); fixes the labelling.
    detector : str
        Recorded in the result.
    max_rms_px : float
        Poses with a larger RMS reprojection error are reported as not found.
    scale_std : float
        Relative standard uncertainty of the target's print scale (pitch); 0 = not declared
        (then listed under ``not_included``).
    """
    board = parse_board(board) if isinstance(board, str) else board
    X_all = board.object_points()
    try:
        if ids is not None:
            ids = np.asarray(ids, int).ravel()
            uv = np.asarray(corners_px, np.float64).reshape(-1, 2)
            X = X_all[ids]
            symmetries = [("identity", np.arange(len(X_all)), np.eye(4))]
        else:
            uv = _board_order(corners_px, board)
            X = X_all
            symmetries = board_symmetries(board)
    except ValueError as exc:
        return _failed(str(exc), detector)
    n = len(uv)
    if n < 4 or not np.all(np.isfinite(uv)):
        return _failed(f"too few valid corners ({n})", detector, n)
    norm = cv2.undistortPoints(uv.reshape(-1, 1, 2), camera.camera_matrix,
                               camera.dist_coeffs).reshape(-1, 2)
    try:
        R0, t0 = dlt_pose(X, norm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return _failed(f"DLT failed: {exc}", detector, n)
    rvec, t, res, J = refine_pose_lm(X, uv, camera, R0, t0)
    rms = float(np.sqrt(np.mean(np.sum(res**2, 1))))
    R = cv2.Rodrigues(rvec)[0]
    if not np.isfinite(rms) or rms > max_rms_px:
        return _failed(f"corners do not fit the board (reprojection RMS {rms:.2f} px > "
                       f"{max_rms_px:g} px)", detector, n)
    if t[2] <= 0:
        return _failed("pose behind the camera", detector, n)
    # the 1, 4 or 8 labellings: T' = T S^-1 (exact, same residuals)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    candidates = [(perm, T @ np.linalg.inv(S)) for _, perm, S in symmetries]
    labelling = "unique" if len(candidates) == 1 else "ambiguous" if prior is None else "prior"
    prior_rot = prior_trans = None
    if prior is not None:
        Rp, tp = _as_prior(prior)
        diag = np.ptp(X_all[:, 0]) + np.ptp(X_all[:, 1])

        def dist(c):
            return _rotation_angle(Rp, c[1][:3, :3]) + np.linalg.norm(c[1][:3, 3] - tp) / diag

        perm, Tg = min(candidates, key=dist)
        prior_rot = float(np.degrees(_rotation_angle(Rp, Tg[:3, :3])))
        prior_trans = float(np.linalg.norm(Tg[:3, 3] - tp))
    else:
        # canonical: target z away from the camera, then target x closest to image +u
        perm, Tg = max(candidates, key=lambda c: (c[1][2, 2] > 0, c[1][0, 0]))
    Rg, tg = Tg[:3, :3], Tg[:3, 3]
    if ids is None:
        ordered = np.empty_like(uv)
        ordered[perm] = uv  # corner k carries board label perm[k]
        X_used = X_all
    else:
        ordered, X_used = uv, X
    rg = cv2.Rodrigues(Rg)[0].ravel()
    proj, Jg = _project(np.concatenate([rg, tg]), X_used.reshape(-1, 1, 3), camera)
    cov = _covariance(ordered - proj, Jg)
    cov_sys = systematic_pose_covariance(X_used, camera, Rg, tg, scale_std)
    missing = []
    if not camera.intrinsics_covariance()[0]:
        missing.append("camera intrinsics (the camera file states no std / covariance)")
    if scale_std <= 0:
        missing.append("target print scale (no tolerance declared)")
    if detector == "opencv":
        # no residual shows a corner bias common to the board; the random u cannot hold it
        missing.append(SB_BIAS_NOTE)
    return TargetPose(
        ok=True, R=Rg, t_mm=tg, rvec_deg=np.degrees(rg), reprojection_rms_px=rms,
        corners_px=ordered, labelling=labelling, error=None, covariance=cov,
        detector=detector, n_corners=n,
        prior_rotation_deg=prior_rot, prior_translation_mm=prior_trans, covariance_systematic=cov_sys,
        not_included=tuple(missing),
    )


# ----------------------------------------------------------------------------------------
# image -> pose
# ----------------------------------------------------------------------------------------
def _opencv_corners(gray: np.ndarray, board: CheckerboardSpec) -> tuple[np.ndarray | None, str | None]:
    flags = cv2.CALIB_CB_ACCURACY
    found, corners = cv2.findChessboardCornersSB(gray, board.pattern_size, flags=flags)
    if not found or corners is None:
        return None, "no board found (findChessboardCornersSB)"
    return corners.reshape(board.rows, board.cols, 2).astype(np.float64), None


def _to_uint8_gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 2 and img.dtype == np.uint8:
        return img
    return np.rint(to_gray01(img) * 255).astype(np.uint8)


def estimate_target_pose(
    image: np.ndarray,
    camera: CameraModel,
    board,
    *,
    detector: str = "robust",
    prior: tuple[np.ndarray, np.ndarray] | None = None,
) -> TargetPose:
    """Measure ``T_cam_target`` in one image.

    Parameters
    ----------
    image : ndarray
        Grey or BGR image.
    camera : CameraModel
        Intrinsics and distortion of the camera that took it.
    board : CheckerboardSpec, CharucoSpec or str
        Board spec (``checkerboard:14x14:2``).
    detector : {"robust", "opencv"}
        Corner detector for checkerboards (ChArUco boards use OpenCV's ChArUco detector).
    prior : (R, t_mm), optional
        Expected ``T_cam_target`` (e.g. from the platform model): resolves the symmetry.

    Returns
    -------
    TargetPose
        ``ok=False`` with a reason when the board is not found (blank image, partial board,
        corners that do not fit): never a guessed pose.
    """
    board = parse_board(board) if isinstance(board, str) else board
    if detector not in DETECTORS:
        raise ValueError(f"detector must be one of {', '.join(DETECTORS)}, got {detector!r}")
    img = np.asarray(image)
    if img.size == 0 or img.ndim not in (2, 3):
        return _failed(f"not an image (shape {img.shape})", detector)
    if camera.image_size is not None and (img.shape[1], img.shape[0]) != tuple(camera.image_size):
        return _failed(f"image is {img.shape[1]}x{img.shape[0]} px, the camera model "
                       f"{camera.image_size[0]}x{camera.image_size[1]}", detector)
    if isinstance(board, CharucoSpec):
        corners, ids = board.detect_corners(_to_uint8_gray(img))
        if len(ids) < 6:
            return _failed(f"no board: {len(ids)} ChArUco corners found (need at least 6)",
                           "charuco")
        return pose_from_corners(corners, camera, board, prior=prior, ids=ids, detector="charuco")
    if detector == "opencv":
        corners, err = _opencv_corners(_to_uint8_gray(img), board)
    else:
        det = detect_checkerboard(img, board.pattern_size)
        corners, err = det.corners_px, det.error
    if err:
        return _failed(err, detector)
    return pose_from_corners(corners, camera, board, prior=prior, detector=detector)
