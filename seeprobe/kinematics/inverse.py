"""Inverse kinematics ``Q = I(S, Φ)`` (Eq. 10) and the pose planning of Eq. 13–14.

The closed form splits the pose into orientation, which only A and C change (two successive
Paden–Kahan sub-problems), and position, which is then linear in x, y, z (Eq. 13–14). It is
exact for nominal Φ and for any Φ whose orientation is reachable (a 5-axis platform reaches
only a 2-parameter family of orientations).
"""

from __future__ import annotations

import numpy as np

from seeprobe.conventions import unwrap_about_deg
from seeprobe.kinematics.model import PlatformGeometry, T_M_cam, T_M_target, chain
from seeprobe.kinematics.se3 import inv_T, rot_axis_angle


class UnreachablePose(ValueError):
    """A requested pose that the platform's axes cannot produce."""


def _subproblem1(omega: np.ndarray, p: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """Angle turning ``p`` onto ``q`` about unit ``omega`` and the mismatch (rad) left over."""
    pp = p - omega * (omega @ p)
    qq = q - omega * (omega @ q)
    theta = float(np.arctan2(omega @ np.cross(pp, qq), pp @ qq))
    # how far q is from the cone p sweeps about omega
    mismatch = float(np.linalg.norm(rot_axis_angle(omega, theta) @ p - q))
    return theta, mismatch


def position_map(a_deg: float, c_deg: float, geometry: PlatformGeometry,
                 phi: np.ndarray | None = None,
                 point_target_mm: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 13: ``p_cam = M·[x, y, z] + u`` for a point of the target at fixed a, c, on the
    geometry with errors ``phi`` (default the nominal).

    Returns ``(M, u)`` with ``p_cam`` the point's coordinates in the camera frame (mm).
    """
    ch = chain(geometry, phi)
    point = np.zeros(3) if point_target_mm is None else np.asarray(point_target_mm, float)
    q = np.array([[0.0, 0.0, 0.0, a_deg, c_deg]])
    T_cam_target = inv_T(T_M_cam(q, ch)) @ T_M_target(q, ch)
    u = (T_cam_target[0, :3, :3] @ point) + T_cam_target[0, :3, 3]
    R_cam = ch.T_Z_cam[:3, :3]  # the camera only translates with X, Y, Z
    M = -R_cam.T @ ch.D
    return M, u


def plan_focus_poses(a_deg: np.ndarray, c_deg: np.ndarray, geometry: PlatformGeometry,
                     focus_point_cam_mm: np.ndarray, *, phi: np.ndarray | None = None,
                     point_target_mm: np.ndarray | None = None) -> np.ndarray:
    """Eq. 14: motor values that hold a target point at the focus point while A and C vary.

    Parameters
    ----------
    a_deg, c_deg : the A and C values of each pose.
    focus_point_cam_mm : (x0, y0, z0), the camera's best-focus point in the camera frame.
    phi : the geometric errors Φ (default none: the nominal geometry).
    point_target_mm : the point of the target held there (default its origin).

    Returns
    -------
    Q : (N, 5) motor values.
    """
    a_deg = np.atleast_1d(np.asarray(a_deg, float))
    c_deg = np.atleast_1d(np.asarray(c_deg, float))
    focus = np.asarray(focus_point_cam_mm, float)
    out = np.zeros((a_deg.size, 5))
    for i, (a, c) in enumerate(zip(a_deg, c_deg, strict=True)):
        M, u = position_map(a, c, geometry, phi, point_target_mm)
        out[i, :3] = np.linalg.solve(M, focus - u)
        out[i, 3:] = (a, c)
    return out


def inverse_closed_form(T_cam_target: np.ndarray, geometry: PlatformGeometry,
                        phi: np.ndarray | None = None, *, c_reference_deg: float = 0.0,
                        tol_deg: float = 1e-6) -> np.ndarray:
    """``Q = I(S, Φ)`` in closed form for one or more poses ``(N, 4, 4)`` or ``(4, 4)``.

    Parameters
    ----------
    T_cam_target : the wanted poses of the target in the camera frame (mm).
    phi : the geometric errors Φ (default none: the nominal geometry); pass the identified Φ
        to command the calibrated platform.
    c_reference_deg : C is returned on the turn nearest this value (a trajectory through
        ±180° passes its previous C here, so the table does not spin a full turn).
    tol_deg : how far the orientation may be from one A and C can produce.

    Returns
    -------
    Q : (N, 5) motor values (x, y, z mm; a, c deg).

    Raises
    ------
    UnreachablePose : when the orientation is not one the A and C axes can produce.
    """
    T = np.asarray(T_cam_target, float).reshape(-1, 4, 4)
    ch = chain(geometry, phi)
    R_cam = ch.T_Z_cam[:3, :3]
    R_ct = ch.T_C_target[:3, :3]
    out = np.zeros((T.shape[0], 5))
    for i, Ti in enumerate(T):
        W = R_cam @ Ti[:3, :3] @ R_ct.T  # = Rot(u_a, a)·Rot(u_c, c)
        a_rad, miss_a = _subproblem1(ch.u_a, ch.u_c, W @ ch.u_c)
        V = rot_axis_angle(ch.u_a, a_rad).T @ W  # = Rot(u_c, c)
        v = np.cross(ch.u_c, [1.0, 0.0, 0.0])
        if np.linalg.norm(v) < 1e-6:
            v = np.cross(ch.u_c, [0.0, 1.0, 0.0])
        v /= np.linalg.norm(v)
        c_rad, miss_c = _subproblem1(ch.u_c, v, V @ v)
        if np.degrees(max(miss_a, miss_c)) > tol_deg:
            raise UnreachablePose(
                f"pose {i + 1}: orientation not reachable by A and C "
                f"(off by {np.degrees(max(miss_a, miss_c)):.4f} deg)"
            )
        a_deg = np.degrees(a_rad - ch.a0_rad)
        c_deg = float(unwrap_about_deg(np.degrees(c_rad - ch.c0_rad), c_reference_deg))
        q = np.array([[0.0, 0.0, 0.0, a_deg, c_deg]])
        # T_M_Z = T_M_target · T_target_cam · T_cam_Z: its translation is D·[x, y, z]
        T_M_Z = T_M_target(q, ch)[0] @ inv_T(Ti) @ inv_T(ch.T_Z_cam)
        out[i, :3] = np.linalg.solve(ch.D, T_M_Z[:3, 3])
        out[i, 3:] = (a_deg, c_deg)
    return out
