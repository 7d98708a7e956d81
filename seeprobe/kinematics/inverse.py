"""The inverse kinematics the pose planning needs (Eq. 13–14): with A and C given, a point of
the target in the camera frame is linear in x, y, z, so holding it at the focus point is a
3x3 linear solve per pose.
"""

from __future__ import annotations

import numpy as np

from seeprobe.kinematics.model import PlatformGeometry, T_M_cam, T_M_target, chain
from seeprobe.kinematics.se3 import inv_T


def position_map(a_deg: float, c_deg: float, geometry: PlatformGeometry,
                 point_target_mm: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 13: ``p_cam = M·[x, y, z] + u`` for a point of the target at fixed a, c.

    Returns ``(M, u)`` with ``p_cam`` the point's coordinates in the camera frame (mm).
    """
    ch = chain(geometry)
    point = np.zeros(3) if point_target_mm is None else np.asarray(point_target_mm, float)
    q = np.array([[0.0, 0.0, 0.0, a_deg, c_deg]])
    T_cam_target = inv_T(T_M_cam(q, ch)) @ T_M_target(q, ch)
    u = (T_cam_target[0, :3, :3] @ point) + T_cam_target[0, :3, 3]
    R_cam = ch.T_Z_cam[:3, :3]  # the camera only translates with X, Y, Z
    M = -R_cam.T @ ch.D
    return M, u


def plan_focus_poses(a_deg: np.ndarray, c_deg: np.ndarray, geometry: PlatformGeometry,
                     focus_point_cam_mm: np.ndarray, *,
                     point_target_mm: np.ndarray | None = None) -> np.ndarray:
    """Eq. 14: motor values that hold a target point at the focus point while A and C vary.

    Parameters
    ----------
    a_deg, c_deg : the A and C values of each pose.
    focus_point_cam_mm : (x0, y0, z0), the camera's best-focus point in the camera frame.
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
        M, u = position_map(a, c, geometry, point_target_mm)
        out[i, :3] = np.linalg.solve(M, focus - u)
        out[i, 3:] = (a, c)
    return out
