"""SE(3) helpers on 4x4 homogeneous matrices (stacked as ``(..., 4, 4)`` arrays).

``T_a_b`` is the pose of frame b in frame a: it maps b-coordinates into a. Angles are radians
inside these functions; conversion to degrees happens at the interfaces.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous transform(s) from rotation(s) ``(..., 3, 3)`` and translation(s) ``(..., 3)``."""
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    shape = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transform(s) without a general matrix inverse."""
    T = np.asarray(T, dtype=float)
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    return make_T(Rt, -np.einsum("...ij,...j->...i", Rt, t))


def trans(t: np.ndarray) -> np.ndarray:
    """Pure translation(s) by ``t`` ``(..., 3)``."""
    t = np.asarray(t, dtype=float)
    return make_T(np.broadcast_to(np.eye(3), t.shape[:-1] + (3, 3)), t)


def rot_axis_angle(u: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
    """Rotation matrices about unit direction ``u`` by angles ``theta_rad`` (right-hand rule).

    Rodrigues' formula, vectorised over ``theta_rad`` (any shape) for one direction ``u``.
    """
    u = np.asarray(u, dtype=float)
    u = u / np.linalg.norm(u)
    theta = np.asarray(theta_rad, dtype=float)
    K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    s = np.sin(theta)[..., None, None]
    c = np.cos(theta)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def rot_about_line(u: np.ndarray, p: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
    """Transform(s) turning about the line through ``p`` with direction ``u`` by ``theta_rad``.

    ``Rot(line, θ) = Trans(p)·Rot(u, θ)·Trans(−p)``, right-hand rule about ``u``.
    """
    R = rot_axis_angle(u, theta_rad)
    p = np.asarray(p, dtype=float)
    return make_T(R, p - np.einsum("...ij,j->...i", R, p))


def pose_from_t_rotvec(t_mm: np.ndarray, rotvec_deg: np.ndarray) -> np.ndarray:
    """4x4 transform from a translation (mm) and a rotation vector (degrees)."""
    R = Rotation.from_rotvec(np.asarray(rotvec_deg, dtype=float), degrees=True).as_matrix()
    return make_T(R, np.asarray(t_mm, dtype=float))


#: central-difference steps of the pose parameters ``[t (mm) x3, δ (rad) x3]``
POSE_STEPS = (1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6)


def perturbed_poses(T: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``T`` (one ``(4, 4)`` or a stack) with pose parameter ``k`` of ``[t, δ]`` moved by
    ``±POSE_STEPS[k]``; a rotation step is ``R = exp([δ]×)·R`` (the identification's
    residual convention, :func:`pose_residual`)."""
    h = POSE_STEPS[k]
    Tp, Tm = np.array(T, dtype=float), np.array(T, dtype=float)
    if k < 3:
        Tp[..., k, 3] += h
        Tm[..., k, 3] -= h
    else:
        d = np.zeros(3)
        d[k - 3] = h
        Tp[..., :3, :3] = Rotation.from_rotvec(d).as_matrix() @ Tp[..., :3, :3]
        Tm[..., :3, :3] = Rotation.from_rotvec(-d).as_matrix() @ Tm[..., :3, :3]
    return Tp, Tm


def pose_residual(T_measured: np.ndarray, T_model: np.ndarray) -> np.ndarray:
    """Pose error ``ΔS`` of Eq. 15 as ``(..., 6)``: ``[t_a − t_d (mm), log(R_a·R_dᵀ)^∨ (rad)]``.

    The rotation part is a left (frame-a) perturbation: ``R_a = exp([δ]×)·R_d``.
    """
    Ta = np.asarray(T_measured, dtype=float)
    Td = np.asarray(T_model, dtype=float)
    dt = Ta[..., :3, 3] - Td[..., :3, 3]
    dR = Ta[..., :3, :3] @ np.swapaxes(Td[..., :3, :3], -1, -2)
    flat = dR.reshape(-1, 3, 3)
    dr = Rotation.from_matrix(flat).as_rotvec().reshape(dR.shape[:-2] + (3,))
    return np.concatenate([dt, dr], axis=-1)


def pose_errors(T_actual: np.ndarray, T_theory: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 21–22: position error ``‖T_a − T_d‖`` (mm) and orientation error
    ``‖log(R_a⁻¹·R_d)^∨‖`` (degrees) for stacked poses."""
    Ta = np.asarray(T_actual, dtype=float).reshape(-1, 4, 4)
    Td = np.asarray(T_theory, dtype=float).reshape(-1, 4, 4)
    dT = np.linalg.norm(Ta[:, :3, 3] - Td[:, :3, 3], axis=1)
    dR = np.swapaxes(Ta[:, :3, :3], -1, -2) @ Td[:, :3, :3]
    dR_deg = np.degrees(np.linalg.norm(Rotation.from_matrix(dR).as_rotvec(), axis=1))
    return dT, dR_deg
