"""One calibration path for the built-in protocol and the offline command.

:func:`calibrate` identifies Φ from motor values and measured poses and returns the parameter
table of the issue (every parameter with nominal, identified, std, status and — simulated
devices — the truth); :func:`calibration_document` adds the validation circle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from seeprobe.kinematics.identification import (
    IdentificationResult,
    free_mask,
    identify,
    parameter_table,
)
from seeprobe.kinematics.model import NAMES, PlatformGeometry, default_status, forward
from seeprobe.kinematics.planning import validation_errors


@dataclass(frozen=True)
class Calibration:
    """An identification with its parameter table and the status of every parameter."""

    result: IdentificationResult
    parameters: list[dict[str, Any]]
    status: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        r = self.result
        return {
            "parameters": self.parameters,
            "rank": r.identifiability.rank,
            "n_parameters": int(r.free.sum()),
            "condition_number": r.identifiability.condition_number,
            "observability_o1": r.identifiability.observability_o1,
            "identification": r.to_dict(),
        }


def calibrate(
    geometry: PlatformGeometry,
    Q: np.ndarray,
    T_measured: np.ndarray,
    *,
    covariance: np.ndarray | None = None,
    method: str = "gauss-newton",
    fix: tuple[str, ...] | list[str] = (),
    truth: np.ndarray | None = None,
    max_iterations: int = 50,
    q_sigma: np.ndarray | None = None,
) -> Calibration:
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


def validation_document(
    geometry: PlatformGeometry, Q: np.ndarray, T_measured: np.ndarray, phi: np.ndarray,
    phi_before: np.ndarray | None = None, *, per_pose: bool = False,
) -> dict[str, Any]:
    """Eq. 21–22 on the validation poses: before (Φ_d) and after (identified Φ)."""
    v = validation_errors(T_measured, Q, geometry, phi_before, phi)
    if not per_pose:
        v.pop("per_pose", None)
    return v


def coverage(parameters: list[dict[str, Any]]) -> dict[str, Any]:
    """Share of identified parameters within 2 and 4 std of the truth (simulated devices)."""
    rows = [p for p in parameters if p["status"] == "identified" and "true" in p and p["std"] > 0]
    if not rows:
        return {}
    z = np.array([(p["identified"] - p["true"]) / p["std"] for p in rows])
    return {
        "n": len(rows),
        "within_2std_pct": float(100.0 * np.mean(np.abs(z) <= 2.0)),
        "within_4std_pct": float(100.0 * np.mean(np.abs(z) <= 4.0)),
        "max_abs_z": float(np.max(np.abs(z))),
    }


def equivalent_truth(
    geometry: PlatformGeometry,
    phi_true: np.ndarray,
    free: np.ndarray,
    q_offset: np.ndarray,
    Q: np.ndarray,
) -> np.ndarray:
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
