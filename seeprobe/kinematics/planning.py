"""Pose planning for identification (Eq. 13–14) and the validation circle (Section 5).

Identification poses vary A and C over their travel while X, Y, Z hold a target point at the
camera's best-focus point (Eq. 14). The (a, c) pairs are either a scrambled Halton sequence
(space filling, from the seed) or chosen greedily from a candidate grid to maximise the
observability index O1 (D-optimal: O1 is the geometric mean of the singular values).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from seeprobe.kinematics.identification import NOMINAL_SIGMA, check_pose_set, jacobian, whitening
from seeprobe.kinematics.inverse import plan_focus_poses
from seeprobe.kinematics.model import NAMES, PlatformGeometry, chain, forward, limit_violations
from seeprobe.kinematics.se3 import rot_axis_angle


class PlanningError(ValueError):
    """A pose plan that cannot be run (outside the limits, unreachable, not identifying)."""


@dataclass(frozen=True)
class PosePlan:
    """Planned motor values and the plan's identifiability."""

    Q: np.ndarray  # (N, 5)
    observability_o1: float | None = None
    condition_number: float | None = None
    rank: int | None = None


def _range(limits: dict, key: str, default: tuple[float, float]) -> tuple[float, float]:
    return tuple(limits.get(key, default))  # type: ignore[return-value]


def _check_limits(Q: np.ndarray, limits: dict, what: str) -> None:
    bad = limit_violations(Q, limits)
    if bad:
        more = f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""
        raise PlanningError(f"{what}: {'; '.join(bad[:3])}{more}")


def plan_identification(geometry: PlatformGeometry, n_poses: int, *, focus_point_cam_mm: np.ndarray,
                        a_range_deg: tuple[float, float] | None = None,
                        c_range_deg: tuple[float, float] | None = None,
                        rng: np.random.Generator | None = None, optimise_o1: bool = False,
                        free: np.ndarray | None = None, n_candidates: int = 400) -> PosePlan:
    """Identification poses: A and C spread over their range, target point held at focus.

    Parameters
    ----------
    n_poses : number of poses.
    focus_point_cam_mm : (x0, y0, z0) of Eq. 14 in the camera frame, where the target
        origin is held.
    a_range_deg, c_range_deg : ranges of A and C (default: the travel limits, C over a turn).
    optimise_o1 : choose the poses greedily from ``n_candidates`` to maximise O1.
    free : mask of identified parameters (for O1 and the rank check).

    Raises
    ------
    PlanningError : poses outside the travel limits, or a pose set that cannot identify
        ``free`` (too few poses, rank deficient).
    """
    from seeprobe.kinematics.identification import IdentificationError, free_mask

    rng = np.random.default_rng(0) if rng is None else rng
    free = free_mask() if free is None else free
    lim = geometry.limits
    a_lo, a_hi = a_range_deg or _range(lim, "a_deg", (-30.0, 30.0))
    c_lo, c_hi = c_range_deg or _range(lim, "c_deg", (-180.0, 180.0))
    if c_hi - c_lo >= 360.0:
        c_hi = c_lo + 360.0 * (1 - 1e-9)  # a full turn: do not plan the same angle twice
    if n_poses < 1:
        raise PlanningError(f"identification needs poses, got n_poses = {n_poses}")
    seed = int(rng.integers(2**31))
    n_pool = max(n_candidates, n_poses) if optimise_o1 else n_poses
    u = qmc.Halton(d=2, scramble=True, seed=seed).random(n_pool)
    a = a_lo + (a_hi - a_lo) * u[:, 0]
    c = c_lo + (c_hi - c_lo) * u[:, 1]
    Q = plan_focus_poses(a, c, geometry, focus_point_cam_mm)
    if optimise_o1:
        inside = np.array([not limit_violations(q, lim) for q in Q])
        Q = Q[inside]
        if Q.shape[0] < n_poses:
            raise PlanningError(
                f"only {Q.shape[0]} of {n_pool} candidate poses are inside the travel limits; "
                f"{n_poses} wanted"
            )
        Q = Q[_greedy_o1(Q, geometry, free, n_poses)]
    _check_limits(Q, lim, "identification poses outside the travel limits")
    try:
        ident = check_pose_set(Q, geometry, free)
    except IdentificationError as exc:
        raise PlanningError(str(exc)) from None
    return PosePlan(Q, ident.observability_o1, ident.condition_number, ident.rank)


def _greedy_o1(Q: np.ndarray, geometry: PlatformGeometry, free: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` poses of ``Q`` chosen greedily to maximise det(JᵀJ) (hence O1)."""
    J = jacobian(Q, geometry, np.zeros(len(NAMES)), free)
    J = np.einsum("nij,njk->nik", whitening(None, NOMINAL_SIGMA, Q.shape[0]), J)
    scale = np.linalg.norm(J.reshape(-1, J.shape[-1]), axis=0)
    J = J / np.where(scale > 0, scale, 1.0)
    P = J.shape[-1]
    info = np.eye(P) * 1e-6
    chosen: list[int] = []
    remaining = list(range(Q.shape[0]))
    for _ in range(n):
        inv = np.linalg.inv(info)
        # det(I + J_i inv J_iᵀ) is the gain in det(info) from adding pose i
        gains = [np.linalg.slogdet(np.eye(6) + J[i] @ inv @ J[i].T)[1] for i in remaining]
        best = remaining.pop(int(np.argmax(gains)))
        chosen.append(best)
        info = info + J[best].T @ J[best]
    return np.array(chosen)


def plan_circle(geometry: PlatformGeometry, n_poses: int = 200, *, focus_point_cam_mm: np.ndarray,
                center_point_target_mm: np.ndarray | None = None, tilt_amplitude_deg: float = 10.0,
                a_start_deg: float = 0.0, c_start_deg: float = 0.0) -> PosePlan:
    """The validation trajectory T1: the target origin on a circle about the camera's Z axis.

    The start pose holds ``center_point_target_mm`` (default the board's centre, supplied by
    the caller) at the focus point with a = ``a_start_deg``, c = ``c_start_deg`` — the target in
    the centre of the view. The target origin then goes round the camera Z axis through the
    focus point by 360° in ``n_poses`` steps while C turns with it and A swings by
    ``±tilt_amplitude_deg`` (one period), X, Y, Z following from Eq. 14 — five-axis linkage.
    With ``tilt_amplitude_deg = 0`` the poses are exactly ``Rz(θ)·S_0``.

    Raises
    ------
    PlanningError : a pose outside the travel limits.
    """
    focus = np.asarray(focus_point_cam_mm, float)
    centre = np.zeros(3) if center_point_target_mm is None else np.asarray(center_point_target_mm)
    Q0 = plan_focus_poses([a_start_deg], [c_start_deg], geometry, focus, point_target_mm=centre)
    T0 = forward(Q0, geometry)[0]
    origin0 = T0[:3, 3]
    ch = chain(geometry)
    # a turn about the camera's Z axis is a turn about the C axis with this sign
    z_cam_in_M = ch.T_Z_cam[:3, :3] @ np.array([0.0, 0.0, 1.0])
    sign = 1.0 if ch.u_c @ z_cam_in_M > 0 else -1.0
    theta = np.arange(n_poses) * 360.0 / n_poses
    Rz = rot_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(theta))
    origins = np.einsum("nij,j->ni", Rz, origin0)  # turned about the camera's Z axis
    a = a_start_deg + tilt_amplitude_deg * np.sin(np.radians(theta))
    c = c_start_deg + sign * theta
    Q = np.zeros((n_poses, 5))
    for i in range(n_poses):
        Q[i] = plan_focus_poses([a[i]], [c[i]], geometry, origins[i])[0]
    # wrap C into the limits when they allow the equivalent angle
    lo, hi = geometry.limits.get("c_deg", (-np.inf, np.inf))
    for i in range(n_poses):
        for k in (-360.0, 360.0):
            if not lo <= Q[i, 4] <= hi and lo <= Q[i, 4] + k <= hi:
                Q[i, 4] += k
    _check_limits(Q, geometry.limits, "validation circle outside the travel limits")
    return PosePlan(Q)


def error_stats(v: np.ndarray) -> dict[str, float]:
    """Mean, max and sample std (ddof=1; 0 for one pose) of per-pose errors."""
    return {"mean": float(np.mean(v)), "max": float(np.max(v)),
            "std": float(np.std(v, ddof=1)) if v.size > 1 else 0.0}


def validation_errors(T_actual: np.ndarray, Q: np.ndarray, geometry: PlatformGeometry,
                      phi_before: np.ndarray | None, phi_after: np.ndarray) -> dict[str, Any]:
    """Eq. 21–22 before (Φ_d) and after (identified Φ) on the same measured poses.

    Returns ``{"position_error_um": {"before": {"mean", "max"}, "after": ...},
    "orientation_error_deg": {...}, "reduction_pct": {"position", "orientation"},
    "per_pose": {...}}``.
    """
    from seeprobe.kinematics.se3 import pose_errors

    dT_b, dR_b = pose_errors(T_actual, forward(Q, geometry, phi_before))
    dT_a, dR_a = pose_errors(T_actual, forward(Q, geometry, phi_after))
    dT_b, dT_a = dT_b * 1e3, dT_a * 1e3

    return {
        "n_poses": int(len(dT_b)),
        "position_error_um": {"before": error_stats(dT_b), "after": error_stats(dT_a)},
        "orientation_error_deg": {"before": error_stats(dR_b), "after": error_stats(dR_a)},
        "reduction_pct": {"position": float(100.0 * (1.0 - np.mean(dT_a) / np.mean(dT_b))),
                          "orientation": float(100.0 * (1.0 - np.mean(dR_a) / np.mean(dR_b)))},
        "per_pose": {"position_before_um": dT_b.tolist(), "position_after_um": dT_a.tolist(),
                     "orientation_before_deg": dR_b.tolist(),
                     "orientation_after_deg": dR_a.tolist()},
    }
