"""One calibration path for the built-in protocol and the offline command.

:func:`calibrate` identifies Φ from motor values and measured poses and returns the parameter
table of the issue (every parameter with nominal, identified, std, status and — simulated
devices — the truth); :func:`refined_calibration` adds the camera refined with the geometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from seeprobe.kinematics.identification import IdentificationResult, free_mask, identify, parameter_table
from seeprobe.kinematics.model import NAMES, PlatformGeometry, default_status, forward
from seeprobe.kinematics.planning import error_stats

if TYPE_CHECKING:
    from seeprobe.kinematics.camera_refine import PoseSolver


@dataclass(frozen=True)
class Calibration:
    """An identification with its parameter table and the status of every parameter."""

    result: IdentificationResult
    parameters: list[dict[str, Any]]
    status: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        r = self.result
        return {"parameters": self.parameters, "rank": r.identifiability.rank,
                "n_parameters": int(r.free.sum()),
                "condition_number": r.identifiability.condition_number,
                "observability_o1": r.identifiability.observability_o1,
                "identification": r.to_dict()}


def calibrate(geometry: PlatformGeometry, Q: np.ndarray, T_measured: np.ndarray, *,
              covariance: np.ndarray | None = None, method: str = "gauss-newton",
              fix: tuple[str, ...] | list[str] = (), truth: np.ndarray | None = None,
              max_iterations: int = 50, q_sigma: np.ndarray | None = None) -> Calibration:
    """Identify Φ (Eq. 15–20) from ``Q`` (N, 5) and ``T_measured`` (N, 4, 4).

    ``fix`` names parameters held at nominal (``E_B0A`` or ``E_B0A_deg``); they are reported
    with status ``fixed``; ``q_sigma`` is the standard uncertainty of the motor values (mm, deg).
    Raises ``IdentificationError`` for a pose set that cannot work.
    """
    names = [f.rsplit("_", 1)[0] if f not in NAMES and f.rsplit("_", 1)[0] in NAMES else f
             for f in fix]
    status = default_status()
    free = free_mask(status, tuple(names))
    for n in names:
        if status[n] == "identified":
            status[n] = "fixed"
    result = identify(Q, T_measured, geometry, free=free, covariance=covariance, method=method,
                      max_iterations=max_iterations, q_sigma=q_sigma)
    table = parameter_table(result, geometry, status=status, truth=truth)
    return Calibration(result, table, status)


def coverage(parameters: list[dict[str, Any]]) -> dict[str, Any]:
    """Share of identified parameters within 2 and 4 std of the truth (simulated devices)."""
    rows = [p for p in parameters if p["status"] == "identified" and "true" in p and p["std"] > 0]
    if not rows:
        return {}
    z = np.array([(p["identified"] - p["true"]) / p["std"] for p in rows])
    return {"n": len(rows), "within_2std_pct": float(100.0 * np.mean(np.abs(z) <= 2.0)),
            "within_4std_pct": float(100.0 * np.mean(np.abs(z) <= 4.0)),
            "max_abs_z": float(np.max(np.abs(z)))}


def equivalent_truth(geometry: PlatformGeometry, phi_true: np.ndarray, free: np.ndarray,
                     q_offset: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """The true Φ expressed in the identified basis, for encoders off by ``q_offset``.

    When the axes truly sit at ``Q + q_offset`` (a one-sided approach leaves every axis behind
    its encoder by half the backlash), the identification can only find the parameters that
    make ``F(Q, Φ)`` equal ``F(Q + q_offset, Φ_true)``: constant offsets of X, Y, Z go into the
    camera mount, of A and C into the merged zero offsets' carriers. This is that Φ, fitted on
    noise-free poses ``Q`` (exact when the offset is representable).
    """
    from scipy.optimize import least_squares

    from seeprobe.kinematics.se3 import pose_residual

    Q = np.asarray(Q, float)
    target = forward(Q + np.asarray(q_offset, float), geometry, phi_true)
    scale = np.array([1.0, 1.0, 1.0, 100.0, 100.0, 100.0])  # rad × 100 mm against mm

    def fun(x: np.ndarray) -> np.ndarray:
        phi = phi_true.copy()
        phi[free] = x
        return (pose_residual(target, forward(Q, geometry, phi)) * scale).ravel()

    sol = least_squares(fun, phi_true[free], method="lm", xtol=1e-15, ftol=1e-15)
    out = phi_true.copy()
    out[free] = sol.x
    return out


def camera_placement(T_true: np.ndarray, T_model: np.ndarray) -> np.ndarray:
    """The best constant rigid transform ``X`` on the camera side: ``T_true ≈ X·T_model``.

    ``X`` is the pose of the model's camera frame in the true camera frame — what no
    camera-side measurement can see (a principal-point error looks like a camera tilt, a
    focal-length error like a depth offset). Fitted by least squares over the poses, positions
    in mm and orientations in rad × 100 mm (the board's size at its distance, as
    :func:`equivalent_truth` weighs them).
    """
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    from seeprobe.kinematics.se3 import pose_residual

    Tt = np.asarray(T_true, float).reshape(-1, 4, 4)
    Tm = np.asarray(T_model, float).reshape(-1, 4, 4)
    scale = np.array([1.0, 1.0, 1.0, 100.0, 100.0, 100.0])

    def X_of(x: np.ndarray) -> np.ndarray:
        X = np.eye(4)
        X[:3, :3] = Rotation.from_rotvec(x[3:]).as_matrix()
        X[:3, 3] = x[:3]
        return X

    def fun(x: np.ndarray) -> np.ndarray:
        return (pose_residual(Tt, X_of(x) @ Tm) * scale).ravel()

    return X_of(least_squares(fun, np.zeros(6), method="lm", xtol=1e-14, ftol=1e-14).x)


def true_validation(
    geometry: PlatformGeometry, Q: np.ndarray, T_true: np.ndarray, phi: np.ndarray,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The model's error against the simulated truth, with the camera placement removed.

    Returns ``(validation_true, camera_placement)``: Eq. 21–22 of ``X·F(Q, Φ)`` against the
    true ``T_cam_target`` (``X`` from :func:`camera_placement`), and ``X`` itself as
    ``rotation_mrad`` (its angle), ``offset_um`` (its translation's length) and components.
    """
    from scipy.spatial.transform import Rotation

    from seeprobe.kinematics.se3 import pose_errors

    T_model = forward(Q, geometry, phi)
    X = camera_placement(T_true, T_model)
    dT, dR = pose_errors(T_true, X @ T_model)
    dT0, dR0 = pose_errors(T_true, T_model)
    dT, dT0 = dT * 1e3, dT0 * 1e3

    rv = Rotation.from_matrix(X[:3, :3]).as_rotvec()
    validation = {
        "n_poses": int(len(dT)),
        "what": "the identified model against the simulated true T_cam_target, after removing "
                "the camera frame's unobservable placement (the best constant rigid transform "
                "on the camera side, fitted over these poses)",
        "position_error_um": error_stats(dT),
        "orientation_error_deg": error_stats(dR),
        "with_placement": {"position_error_um": error_stats(dT0),
                           "orientation_error_deg": error_stats(dR0)},
    }
    placement = {
        "what": "pose of the model's camera frame in the true camera frame (constant over the "
                "poses; no camera-side measurement can see it)",
        "rotation_mrad": float(np.linalg.norm(rv) * 1e3),
        "offset_um": float(np.linalg.norm(X[:3, 3]) * 1e3),
        "rotvec_mrad": (rv * 1e3).tolist(),
        "t_um": (X[:3, 3] * 1e3).tolist(),
    }
    return validation, placement


#: condition number of the scaled identification Jacobian above which a pose set is reported
#: as ill-conditioned (the protocol's planned sets sit near 10²; A within ±0.1° gives ≈ 10⁴)
ILL_CONDITIONED = 1e3


def pose_set_warnings(result: IdentificationResult) -> list[str]:
    """Warnings about a pose set that identifies, but poorly (ill-conditioned)."""
    ident = result.identifiability
    if ident.condition_number <= ILL_CONDITIONED:
        return []
    combo = ", ".join(f"{k} ({v:+.2f})" for k, v in ident.weakest_direction.items())
    return [f"ill-conditioned pose set: condition number {ident.condition_number:.3g} > "
            f"{ILL_CONDITIONED:g}; weakest direction: {combo}. The std are honest but large; "
            "vary A, C and X, Y, Z more"]


def refined_calibration(geometry: PlatformGeometry, two_step: Calibration, Q: np.ndarray,
                        corners_px: np.ndarray, sigma_px: np.ndarray, obj_mm: np.ndarray,
                        camera_theta: np.ndarray, camera_std: np.ndarray, *,
                        solve_poses: PoseSolver, q_sigma: np.ndarray | None = None,
                        pose_covariance: np.ndarray | None = None,
                        target_scale_std_ppm: float = 0.0, truth: np.ndarray | None = None,
                        true_theta: np.ndarray | None = None) -> tuple[dict[str, Any], Any]:
    """The camera refined with the geometry, started from the two-step calibration.

    Returns the ``calibration`` document (as :meth:`Calibration.to_dict`, the intrinsics
    appended to ``parameters``, plus ``camera_refinement``) and the
    :class:`~seeprobe.kinematics.camera_refine.CameraRefinement`; ``solve_poses`` is the
    :data:`~seeprobe.kinematics.camera_refine.PoseSolver` :func:`refine_camera` re-solves
    the poses with.
    """
    from seeprobe.kinematics.camera_refine import refine_camera

    ref = refine_camera(Q, corners_px, sigma_px, obj_mm, geometry, camera_theta, camera_std,
                        two_step.result, solve_poses=solve_poses, q_sigma=q_sigma,
                        pose_covariance=pose_covariance,
                        target_scale_std_ppm=target_scale_std_ppm)
    table = (parameter_table(ref.result, geometry, status=two_step.status, truth=truth)
             + ref.camera_rows(true_theta))  # the geometric rows, then the camera's
    ident = ref.identifiability
    two = two_step.to_dict()
    doc = {
        "method": "refined-camera",
        **two,
        "parameters": table,
        "identification": {**two["identification"], "method": "refined-camera",
                           "sigma0_squared": ref.result.sigma0_squared,
                           "iterations": ref.result.iterations,
                           "converged": ref.result.converged},
        "camera_refinement": {**ref.to_dict(), "rank_with_camera": ident.rank,
                              "n_parameters_with_camera": len(ident.names),
                              "condition_number_with_camera": ident.condition_number},
        "warnings": pose_set_warnings(two_step.result),
    }
    return doc, ref


def predicted_pose_std(Q: np.ndarray, geometry: PlatformGeometry, phi: np.ndarray,
                       covariance: dict[str, Any] | None) -> np.ndarray | None:
    """Standard uncertainty ``(N, 6)`` of predicted poses ``[t (mm), δ (deg)]`` from a
    MODEL.yaml ``covariance`` (``parameters`` with units, ``matrix`` in those units).

    Only the geometric block matters: the predicted ``T_cam_target`` does not depend on the
    intrinsics (their covariance with the geometry is already in that block). ``None`` when
    the model carries no covariance.
    """
    from seeprobe.kinematics.identification import jacobian
    from seeprobe.kinematics.model import PARAMETERS

    if not covariance or not covariance.get("parameters"):
        return None
    labels = list(covariance["parameters"])
    C = np.asarray(covariance["matrix"], float)
    index = {p.label: i for i, p in enumerate(PARAMETERS)}
    keep = [k for k, lab in enumerate(labels) if lab in index]
    if not keep:
        return None
    rows = [index[labels[k]] for k in keep]
    free = np.zeros(len(PARAMETERS), bool)
    free[rows] = True
    order = np.argsort(rows)  # jacobian columns follow the parameter order
    keep = np.asarray(keep)[order]
    rows = np.asarray(rows)[order]
    to_rep = np.array([PARAMETERS[i].to_report for i in rows])
    C_int = C[np.ix_(keep, keep)] / np.outer(to_rep, to_rep)
    J = jacobian(np.asarray(Q, float), geometry, phi, free)  # (N, 6, P) internal units
    cov = np.einsum("nik,kl,njl->nij", J, C_int, J)
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0)).copy()
    std[:, 3:] = np.degrees(std[:, 3:])
    return std
