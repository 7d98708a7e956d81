"""The camera refined with the geometry: intrinsics identified from the corners through the chain.

The two-step method (the paper's) measures each pose by PnP with the camera file's intrinsics
and then fits Φ to those poses; whatever is wrong in the camera file becomes a pose-dependent
measurement error the geometry cannot absorb. Here the board's corners are predicted through
the kinematic chain and the camera, ``px_ij = π(θ, F(Q_i, Φ)·X_j)``, and Φ and the intrinsics θ
(``fx, fy, cx, cy, k1, k2, p1, p2, k3``, those the camera file states a std for) are fitted
together, the camera file's values and std entering as a prior.

Some directions a pose set cannot separate: a principal-point shift is nearly a camera tilt
(T_Z_cam.r_x, r_y), a focal-length change nearly a mount depth (T_Z_cam.t_z) unless Z travels
far. They are not dropped: they stay at the prior's value within its std, and the parameters
they trade with get the prior's uncertainty through the joint covariance. The identifiability
analysis names them (:attr:`CameraRefinement.separability`).

Pixel residuals of one pose are correlated through the motor values' noise: their covariance
is ``σ²·I + J_q Σ_q J_qᵀ`` (a rank-5 update), whitened exactly by its low-rank square root.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from seeprobe.kinematics.identification import (
    _STEP,
    Identifiability,
    IdentificationResult,
    identifiability,
)
from seeprobe.kinematics.model import N_PARAMS, NAMES, TO_REPORT, PlatformGeometry, forward
from seeprobe.kinematics.se3 import POSE_STEPS, perturbed_poses

#: intrinsics in CAMERA.yaml's ``std`` order, with their finite-difference steps
INTRINSICS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
#: what the refinement may estimate: the intrinsics, then the target's print scale (ppm) —
#: a scale error of the board is a depth / focal-length error no pose set separates, so it
#: is a parameter with its declared std as prior, not an unseen bias
SENSOR_PARAMS = (*INTRINSICS, "target_scale")
_UNITS = ("px",) * 4 + ("1",) * 5 + ("ppm",)
_THETA_STEP = np.array([1e-2, 1e-2, 1e-2, 1e-2, 1e-5, 1e-5, 1e-6, 1e-6, 1e-5, 0.1])
#: a-priori ratio data-only std / prior std above which an intrinsic counts as not separable
SEPARABLE_RATIO = 1.0
#: PnP of each pose's corners ``(N, M, 2)`` of the board ``(M, 3)`` mm with the camera ``θ``
#: (the target scale, ppm, as a 10th entry when given) from ``T_init (N, 4, 4)``: the poses
#: ``(N, 4, 4)``; the kinds layer supplies the project's one least-squares PnP (vision's)
PoseSolver = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def camera_vector(camera_matrix: np.ndarray, dist_coeffs: np.ndarray) -> np.ndarray:
    """``θ = (fx, fy, cx, cy, k1, k2, p1, p2, k3)`` of a camera matrix and distortion.

    Examples
    --------
    >>> camera_vector(np.array([[2400, 0, 640], [0, 2400, 512], [0, 0, 1.]]), np.zeros(5))[:4]
    array([2400., 2400.,  640.,  512.])
    """
    K = np.asarray(camera_matrix, float)
    d = np.zeros(5)
    d[: min(5, np.size(dist_coeffs))] = np.ravel(dist_coeffs)[:5]
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], *d])


def camera_matrices(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`camera_vector`: ``(K (3, 3), dist (5,))``."""
    fx, fy, cx, cy = theta[:4]
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), np.array(theta[4:9], float)


def project(theta: np.ndarray, T_cam_obj: np.ndarray, obj_mm: np.ndarray) -> np.ndarray:
    """Pixels ``(N, M, 2)`` of object points ``(M, 3)`` at poses ``(N, 4, 4)``: pinhole with
    OpenCV's 5-coefficient distortion (the same model as ``cv2.projectPoints``)."""
    P = np.einsum("nij,mj->nmi", T_cam_obj[:, :3, :3], obj_mm) + T_cam_obj[:, None, :3, 3]
    x = P[..., 0] / P[..., 2]
    y = P[..., 1] / P[..., 2]
    fx, fy, cx, cy, k1, k2, p1, p2, k3 = theta
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([fx * xd + cx, fy * yd + cy], axis=-1)


@dataclass(frozen=True)
class _Problem:
    Q: np.ndarray
    corners: np.ndarray  # (N, M, 2)
    obj: np.ndarray
    geometry: PlatformGeometry
    free: np.ndarray
    est: np.ndarray  # bool (9,): intrinsics estimated
    theta0: np.ndarray
    theta_std: np.ndarray
    sigma_px: np.ndarray  # (N,)
    q_sigma: np.ndarray | None
    pose_sigma: np.ndarray | None  # (6,) unmodelled pose scatter [t (mm), δ (rad)]

    def split(self, x: np.ndarray, phi_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi = phi_base.copy()
        nf = int(self.free.sum())
        phi[self.free] = x[:nf]
        theta = self.theta0.copy()
        theta[self.est] = x[nf:]
        return phi, theta

    def pixels(self, phi: np.ndarray, theta: np.ndarray, Q: np.ndarray | None = None,
               ) -> np.ndarray:
        T = forward(self.Q if Q is None else Q, self.geometry, phi)
        return project(theta[:9], T, self.obj * (1.0 + 1e-6 * theta[9]))


def _whiteners(p: _Problem, phi: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose ``(Ũ (N, 2M, k), d (N, k))`` with ``C^{-1/2} r = (r + Ũ(d ⊙ Ũᵀr))/σ``.

    ``C = σ²·I + J_q Σ_q J_qᵀ + J_S Σ_S J_Sᵀ``: pixel noise, the motor values' noise, and the
    pose scatter the model does not explain (``pose_sigma``), each a low-rank term.
    """
    n, m = p.corners.shape[:2]
    cols = []
    if p.q_sigma is not None and np.any(np.asarray(p.q_sigma) > 0):
        for k in range(5):
            dq = np.zeros(5)
            dq[k] = 1e-3
            cols.append(p.q_sigma[k] * (p.pixels(phi, theta, p.Q + dq)
                                        - p.pixels(phi, theta, p.Q - dq)).reshape(n, -1) / 2e-3)
    if p.pose_sigma is not None and np.any(p.pose_sigma > 0):
        T = forward(p.Q, p.geometry, phi)
        obj = p.obj * (1.0 + 1e-6 * theta[9])
        for k in range(6):
            Tp, Tm = perturbed_poses(T, k)
            dpx = (project(theta[:9], Tp, obj) - project(theta[:9], Tm, obj)).reshape(n, -1) / (
                2 * POSE_STEPS[k])
            cols.append(p.pose_sigma[k] * dpx)
    if not cols:
        return np.zeros((n, 2 * m, 0)), np.zeros((n, 0))
    U = np.stack(cols, axis=-1) / p.sigma_px[:, None, None]
    Ut, d = np.zeros_like(U), np.zeros((n, U.shape[-1]))
    for i in range(n):
        q, s, _ = np.linalg.svd(U[i], full_matrices=False)
        Ut[i], d[i] = q, 1.0 / np.sqrt(1.0 + s**2) - 1.0
    return Ut, d


def unexplained_pose_sigma(result: IdentificationResult, E: np.ndarray,
                           covariance: np.ndarray) -> np.ndarray:
    """Per-component pose scatter ``[t (mm), δ (rad)]`` the measurement noise does not
    explain, from the two-step fit's residuals (method of moments, dof-corrected)."""
    n, p = E.shape[0], int(result.free.sum())
    scale = n * 6 / max(n * 6 - p, 1)
    excess = np.mean(E**2, axis=0) * scale - np.mean(np.diagonal(covariance, axis1=1, axis2=2),
                                                     axis=0)
    return np.sqrt(np.maximum(excess, 0.0))


def _white(r: np.ndarray, p: _Problem, Ut: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Whitened pixel residuals ``(N, 2M[, k])`` (columns whitened alike when 3-D)."""
    if r.ndim == 2:
        proj = np.einsum("nik,ni->nk", Ut, r)
        return (r + np.einsum("nik,nk->ni", Ut, d * proj)) / p.sigma_px[:, None]
    proj = np.einsum("nik,nic->nkc", Ut, r)
    return (r + np.einsum("nik,nkc->nic", Ut, d[:, :, None] * proj)) / p.sigma_px[:, None, None]


def _residual_and_jacobian(p: _Problem, phi: np.ndarray, theta: np.ndarray, Ut, d,
                           ) -> tuple[np.ndarray, np.ndarray, int]:
    """Stacked whitened residuals (data rows, then prior rows), Jacobian, number of data rows."""
    n, m = p.corners.shape[:2]
    base = p.pixels(phi, theta)
    r = _white((p.corners - base).reshape(n, -1), p, Ut, d).ravel()
    cols = []
    for i in np.flatnonzero(p.free):
        h = _STEP[i]
        dp = np.zeros(N_PARAMS)
        dp[i] = h
        cols.append(((p.pixels(phi + dp, theta) - p.pixels(phi - dp, theta)) / (2 * h))
                    .reshape(n, -1))
    for k in np.flatnonzero(p.est):
        h = _THETA_STEP[k]
        dt = np.zeros(len(SENSOR_PARAMS))
        dt[k] = h
        cols.append(((p.pixels(phi, theta + dt) - p.pixels(phi, theta - dt)) / (2 * h))
                    .reshape(n, -1))
    J = _white(np.stack(cols, axis=-1), p, Ut, d).reshape(n * 2 * m, -1)
    # prior rows: (θ0 − θ)/σ_θ, so that r = y − f as for the data
    prior_r = (p.theta0[p.est] - theta[p.est]) / p.theta_std[p.est]
    prior_J = np.zeros((int(p.est.sum()), J.shape[1]))
    prior_J[:, int(p.free.sum()):] = np.diag(1.0 / p.theta_std[p.est])
    return np.concatenate([r, prior_r]), np.vstack([J, prior_J]), r.size


@dataclass(frozen=True)
class CameraRefinement:
    """Φ and the camera identified together; the joint covariance in internal units
    (geometric: mm, rad; intrinsics: px and 1), free geometric parameters first."""

    result: IdentificationResult  # the geometric part (std from the joint covariance)
    theta: np.ndarray  # (10,) refined intrinsics and target scale (SENSOR_PARAMS)
    theta0: np.ndarray  # (10,) the camera file's, and scale 0
    theta_std_prior: np.ndarray
    theta_std: np.ndarray  # (10,) posterior std, 0 where not estimated
    estimated: np.ndarray  # bool (10,)
    covariance: np.ndarray  # joint (P_free + n_est)²
    names: tuple[str, ...]  # joint parameter labels with units
    separability: dict[str, dict[str, Any]]
    identifiability: Identifiability  # of the data rows, geometry and intrinsics together
    pixel_rms_px: float
    unexplained_pose_sigma: np.ndarray  # (6,) mm, rad: weighted as per-pose noise

    def camera_doc(self, image_size: tuple[int, int] | None) -> dict[str, Any]:
        """CAMERA.yaml-style mapping of the refined camera with its posterior std."""
        K, dist = camera_matrices(self.theta[:9])
        doc: dict[str, Any] = {"camera_matrix": K.tolist(), "dist_coeffs": dist.tolist()}
        if image_size is not None:
            doc = {"image_size": list(image_size), **doc}
        doc["std"] = {k: float(s) for k, s, e in zip(INTRINSICS, self.theta_std[:9],
                                                      self.estimated[:9], strict=True) if e}
        doc["refined_with_platform"] = True
        return doc

    def camera_rows(self, true_theta: np.ndarray | None = None) -> list[dict[str, Any]]:
        """Parameter-table rows of the intrinsics (``camera.fx_px`` ...)."""
        rows = []
        for k, name in enumerate(SENSOR_PARAMS):
            sep = self.separability.get(name)
            row: dict[str, Any] = {
                "name": _label(k), "nominal": float(self.theta0[k]),
                "identified": float(self.theta[k]), "std": float(self.theta_std[k]),
                "prior_std": float(self.theta_std_prior[k]),
                "status": ("fixed" if not self.estimated[k] else
                           "identified" if sep and sep["separable"] else "prior-held"),
            }
            if sep and not sep["separable"]:
                row["merged_into"] = sep["note"]
            if true_theta is not None and k < len(true_theta):  # a truth without the scale
                row["true"] = float(true_theta[k])
            rows.append(row)
        return rows

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "camera refined with the geometry (corners through the chain, the camera "
                      "file as prior)",
            "pixel_rms_px": self.pixel_rms_px,
            "unexplained_pose_sigma": {
                "t_um": (self.unexplained_pose_sigma[:3] * 1e3).tolist(),
                "r_urad": (self.unexplained_pose_sigma[3:] * 1e6).tolist(),
                "what": "pose scatter the model leaves beyond the PnP noise, weighted as "
                        "per-pose noise (widens the std for real-rig errors outside the model)"},
            "sigma0_squared": self.result.sigma0_squared,
            "iterations": self.result.iterations,
            "converged": self.result.converged,
            "extended_identifiability": self.identifiability.to_dict(),
            "separability": self.separability,
        }

    def covariance_report(self) -> np.ndarray:
        """The joint covariance in reported units (mm, deg; px, 1)."""
        f = np.concatenate([TO_REPORT[self.result.free], np.ones(int(self.estimated.sum()))])
        return self.covariance * np.outer(f, f)


def _fit(p: _Problem, phi: np.ndarray, theta: np.ndarray, max_iterations: int = 30,
         tol: float = 1e-10):
    """Gauss–Newton on the whitened problem from ``(phi, theta)``."""
    Ut, d = _whiteners(p, phi, theta)
    r, J, n_data = _residual_and_jacobian(p, phi, theta, Ut, d)
    cost0 = float(r @ r)
    r_before = r[:n_data].copy()
    converged, it = False, 0
    free, est = p.free, p.est
    while it < max_iterations:
        it += 1
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        x = np.concatenate([phi[free], theta[est]]) + step
        phi_new, theta_new = p.split(x, phi)
        r_new, J_new, _ = _residual_and_jacobian(p, phi_new, theta_new, Ut, d)
        cost = float(r_new @ r_new)
        if cost > cost0 * (1 + 1e-12):  # no descent: keep the last point
            converged = abs(cost - cost0) <= 1e-8 * cost0
            break
        phi, theta, r, J = phi_new, theta_new, r_new, J_new
        if cost0 - cost <= tol * max(cost, 1.0):
            converged = True
            break
        cost0 = cost
    return phi, theta, r, J, n_data, r_before, it, converged


def refine_camera(Q: np.ndarray, corners_px: np.ndarray, sigma_px: np.ndarray, obj_mm: np.ndarray,
                  geometry: PlatformGeometry, theta0: np.ndarray, theta_std: np.ndarray,
                  start: IdentificationResult, *, target_scale_std_ppm: float = 0.0,
                  solve_poses: PoseSolver, q_sigma: np.ndarray | None = None,
                  pose_covariance: np.ndarray | None = None) -> CameraRefinement:
    """Identify Φ and the camera from corners ``(N, M, 2)`` through the chain.

    Parameters
    ----------
    Q : (N, 5) motor values of the identification poses.
    corners_px : (N, M, 2) measured corners in board order (full-frame pixels).
    sigma_px : (N,) per-coordinate pixel σ of each pose's corners.
    obj_mm : (M, 3) the board's corners in the target frame.
    theta0, theta_std : the camera file's intrinsics (9,) and their std (0: held fixed).
    target_scale_std_ppm : declared std of the target's print scale (0: held at nominal).
    start : the two-step identification (its Φ is the start, its mask the free set).
    solve_poses : the project's PnP (:data:`PoseSolver`, from the kinds layer: kinematics
        imports no vision) that re-solves the poses with the fitted camera.
    q_sigma : standard uncertainty of the motor values (mm, deg).
    pose_covariance : (N, 6, 6) the PnP covariance of each pose; when given, a second pass
        weights the pose scatter the fitted model leaves beyond it
        (:func:`unexplained_pose_sigma`) as per-pose noise: real-rig errors outside the model
        then widen the std instead of biasing them unseen.
    """
    Q = np.asarray(Q, float)
    corners = np.asarray(corners_px, float)
    theta_std = np.append(np.asarray(theta_std, float)[:9], float(target_scale_std_ppm))
    theta0 = np.append(np.asarray(theta0, float)[:9], 0.0)
    est = theta_std > 0
    free = start.free
    p = _Problem(Q, corners, np.asarray(obj_mm, float), geometry, free, est,
                 theta0, np.where(est, theta_std, 1.0),
                 np.maximum(np.asarray(sigma_px, float), 1e-4), q_sigma, None)
    phi, theta, r, J, n_data, r_before, it, converged = _fit(p, start.phi.copy(),
                                                            p.theta0.copy())
    pose_sigma_used = np.zeros(6)
    if pose_covariance is not None:
        # second pass: the pose scatter the fitted model leaves beyond the PnP noise is
        # weighted as per-pose noise (real-rig errors outside the model widen the std)
        from seeprobe.kinematics.se3 import pose_residual

        T_fit = forward(Q, geometry, phi)
        E = pose_residual(solve_poses(corners, p.obj, theta, T_fit), T_fit)
        pose_sigma_used = unexplained_pose_sigma(start, E, np.asarray(pose_covariance, float))
        if np.any(pose_sigma_used > 0):
            p = _Problem(Q, corners, p.obj, geometry, free, est, p.theta0, p.theta_std,
                         p.sigma_px, q_sigma, pose_sigma_used)
            phi, theta, r, J, n_data, _, it2, converged = _fit(p, phi, theta)
            it += it2
    n_params = J.shape[1]
    dof = max(r.size - n_params, 1)
    s2 = float(r @ r / dof)
    # never narrower than the a-priori noise: each pose's σ comes from its own PnP residuals
    # (the camera file's misfit included), so σ0² < 1 says the refined model fits better than
    # the file's, not that the corners are better than measured (image mode: σ0² ≈ 0.3)
    cov = np.linalg.pinv(J.T @ J) * max(s2, 1.0)
    nf = int(free.sum())
    std = np.zeros(N_PARAMS)
    std[free] = np.sqrt(np.diag(cov)[:nf])
    theta_post = np.zeros(len(SENSOR_PARAMS))
    theta_post[est] = np.sqrt(np.diag(cov)[nf:])
    names = tuple([f"{NAMES[i]}_{'mm' if TO_REPORT[i] == 1 else 'deg'}" for i in np.flatnonzero(free)]
                  + [_label(k) for k in np.flatnonzero(est)])
    J_data = J[:n_data]
    ident = identifiability(J_data.reshape(Q.shape[0], -1, n_params)
                            if n_data % Q.shape[0] == 0 else J_data[None], names)
    sep = _separability(J_data, nf, est, p.theta_std, s2, names)
    E_after = r[:n_data]
    geometric = IdentificationResult(
        method="refined-camera", phi=phi, std=std, covariance=cov[:nf, :nf], free=free,
        iterations=it, converged=converged, n_poses=Q.shape[0], sigma0_squared=s2,
        residual_rms_before={"whitened_pixel": float(np.sqrt(np.mean(r_before**2)))},
        residual_rms_after={"whitened_pixel": float(np.sqrt(np.mean(E_after**2)))},
        identifiability=ident, history=[])
    pix = corners - p.pixels(phi, theta)
    return CameraRefinement(geometric, theta, p.theta0, np.where(est, theta_std, 0.0),
                            theta_post, est, cov, names, sep, ident,
                            float(np.sqrt(np.mean(np.sum(pix**2, axis=-1)))),
                            pose_sigma_used)


def _separability(J_data: np.ndarray, nf: int, est: np.ndarray, prior_std: np.ndarray,
                  s2: float, names: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Per estimated intrinsic: its std from the data alone against the prior's, and — when
    the data cannot beat the prior — the geometric parameters it trades with."""
    out: dict[str, dict[str, Any]] = {}
    norms = np.maximum(np.linalg.norm(J_data, axis=0), 1e-300)
    A = J_data / norms
    for j, k in enumerate(np.flatnonzero(est)):
        col = nf + j
        others = np.delete(np.arange(A.shape[1]), col)
        coef, *_ = np.linalg.lstsq(A[:, others], A[:, col], rcond=None)
        resid = A[:, col] - A[:, others] @ coef
        # the data's marginal std: the part of the column no other parameter can mimic
        # (Schur complement of the information matrix); infinite when nothing is left
        independent = float(np.linalg.norm(resid))
        data_std = (float(np.sqrt(s2)) / (independent * norms[col]) if independent > 1e-12
                    else float("inf"))
        ratio = data_std / float(prior_std[k])
        partners = [names[others[i]] for i in np.argsort(-np.abs(coef))[:2]]
        separable = ratio < SEPARABLE_RATIO
        entry = {"data_only_std": data_std, "prior_std": float(prior_std[k]),
                 "ratio": ratio, "separable": bool(separable),
                 "independent_part": independent, "trades_with": partners}
        if not separable:
            entry["note"] = (f"the pose set cannot separate {SENSOR_PARAMS[k]} from "
                             f"{' and '.join(partners)}: held near the camera file's value "
                             "within its std (the joint covariance carries that std into them)")
        out[SENSOR_PARAMS[k]] = entry
    return out


def _label(k: int) -> str:
    """``camera.fx_px`` … ``camera.k1_1``, ``target.scale_ppm``."""
    return "target.scale_ppm" if k == 9 else f"camera.{SENSOR_PARAMS[k]}_{_UNITS[k]}"
