"""Identification of Φ from measured poses (Eq. 15–20) and its identifiability.

The pose error ``ΔS_i = S_ai − S_di`` (Eq. 15) is taken as ``[t_a − t_d, log(R_a R_dᵀ)^∨]``
(mm, rad). Residuals are whitened with each pose's measurement covariance (from the PnP
Jacobian) when given, else with per-component standard deviations estimated from a first
unweighted pass, so that ``(JᵀWJ)⁻¹`` scaled by the reduced χ² is the covariance of Φ.

Two solvers: the paper's iteration ``ΔΦ = (JᵀJ)⁻¹JᵀE``, ``Φ_{j+1} = Φ_j + ΔΦ`` (Gauss–Newton,
stopped when the relative change of the residual norm and the step fall below tolerances), and
Levenberg–Marquardt through :func:`scipy.optimize.least_squares`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from seeprobe.kinematics.model import (
    INDEX,
    MERGED_INTO,
    N_PARAMS,
    NAMES,
    PARAMETERS,
    TO_REPORT,
    PlatformGeometry,
    default_status,
    forward,
)
from seeprobe.kinematics.se3 import pose_residual

#: finite-difference steps (internal units: mm, rad)
_STEP = np.array([1e-4 if p.unit == "mm" else 1e-6 for p in PARAMETERS])

#: a-priori measurement standard deviations used before any measurement (planning): mm, rad
NOMINAL_SIGMA = np.array([0.001, 0.001, 0.003, 1e-5, 1e-5, 1e-5])


class IdentificationError(ValueError):
    """The pose set cannot identify the parameters (too few poses, rank deficient)."""


def residuals(
    Q: np.ndarray, T_measured: np.ndarray, geometry: PlatformGeometry, phi: np.ndarray
) -> np.ndarray:
    """Pose errors ``ΔS`` (N, 6) of measured poses against the model ``F(Q, Φ)``."""
    return pose_residual(T_measured, forward(Q, geometry, phi))


def jacobian(
    Q: np.ndarray, geometry: PlatformGeometry, phi: np.ndarray, free: np.ndarray | None = None
) -> np.ndarray:
    """Identification Jacobian ``J = ∂F/∂Φ`` (Eq. 17) as ``(N, 6, P_free)``, central differences.

    Rows are the pose error components ``[t (mm), r (rad)]``; columns internal units.
    """
    phi = np.asarray(phi, float)
    idx = np.flatnonzero(np.ones(N_PARAMS, bool) if free is None else free)
    T0 = forward(Q, geometry, phi)
    J = np.zeros((T0.shape[0], 6, idx.size))
    for k, i in enumerate(idx):
        h = _STEP[i]
        dp = np.zeros(N_PARAMS)
        dp[i] = h
        Tp = forward(Q, geometry, phi + dp)
        Tm = forward(Q, geometry, phi - dp)
        J[:, :, k] = pose_residual(Tp, Tm) / (2.0 * h)
    return J


def motor_covariance(Q: np.ndarray, geometry: PlatformGeometry, phi: np.ndarray,
                     q_sigma: np.ndarray) -> np.ndarray:
    """Pose covariance ``J_Q·Σ_Q·J_Qᵀ`` (N, 6, 6) caused by motor-value uncertainty."""
    Q = np.asarray(Q, float)
    sig = np.asarray(q_sigma, float)
    JQ = np.zeros((Q.shape[0], 6, 5))
    for k in range(5):
        h = 1e-3
        dq = np.zeros(5)
        dq[k] = h
        JQ[:, :, k] = pose_residual(forward(Q + dq, geometry, phi),
                                    forward(Q - dq, geometry, phi)) / (2 * h)
    return np.einsum("nik,k,njk->nij", JQ, sig**2, JQ)


def whitening(cov: np.ndarray | None, sigma: np.ndarray | None, n: int) -> np.ndarray:
    """Per-pose whitening matrices ``L⁻¹`` (N, 6, 6) from covariances or standard deviations."""
    if cov is not None:
        cov = np.asarray(cov, float).reshape(n, 6, 6)
        out = np.zeros_like(cov)
        for i, C in enumerate(cov):
            C = 0.5 * (C + C.T) + np.eye(6) * 1e-18
            out[i] = np.linalg.inv(np.linalg.cholesky(C))
        return out
    s = NOMINAL_SIGMA if sigma is None else np.asarray(sigma, float)
    return np.broadcast_to(np.diag(1.0 / s), (n, 6, 6)).copy()


@dataclass(frozen=True)
class Identifiability:
    """SVD of the scaled identification Jacobian (rows whitened, columns unit norm)."""

    names: tuple[str, ...]
    singular_values: np.ndarray
    rank: int
    condition_number: float
    observability_o1: float
    weakest_direction: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {"parameters": list(self.names), "singular_values": self.singular_values.tolist(),
                "rank": self.rank, "n_parameters": len(self.names),
                "condition_number": self.condition_number,
                "observability_o1": self.observability_o1,
                "weakest_direction": self.weakest_direction}


def identifiability(J_white: np.ndarray, names: tuple[str, ...]) -> Identifiability:
    """Rank, condition number and observability index O1 of a whitened Jacobian.

    Columns are scaled to unit norm (so units do not matter). O1 (Borm & Menq) is
    ``(σ_1···σ_n)^(1/n) / √m`` with m the number of poses (``J_white`` is ``(m, rows, n)``; a
    2-D Jacobian counts its rows); the rank counts singular values above ``1e-9·σ_max``.
    """
    A = J_white.reshape(-1, J_white.shape[-1])
    norms = np.linalg.norm(A, axis=0)
    zero = norms <= 0
    norms[zero] = 1.0
    A = A / norms
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(s > 1e-9 * s[0])) if s.size else 0
    if zero.any():
        rank = min(rank, int((~zero).sum()))
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    m = J_white.shape[0] if J_white.ndim == 3 else A.shape[0]
    o1 = float(np.exp(np.mean(np.log(np.maximum(s, 1e-300)))) / np.sqrt(m))
    v = Vt[-1]
    order = np.argsort(-np.abs(v))[:4]
    weakest = {names[i]: float(v[i]) for i in order if abs(v[i]) > 0.1}
    return Identifiability(tuple(names), s, rank, cond, o1, weakest)


def free_mask(status: dict[str, str] | None = None, fixed: tuple[str, ...] = ()) -> np.ndarray:
    """Boolean mask of parameters to identify (status ``identified`` and not in ``fixed``)."""
    st = default_status() if status is None else status
    for name in fixed:
        if name not in INDEX:
            raise KeyError(f"unknown parameter {name!r}; known: {', '.join(NAMES)}")
    return np.array([st[n] == "identified" and n not in fixed for n in NAMES])


def check_pose_set(Q: np.ndarray, geometry: PlatformGeometry, free: np.ndarray) -> Identifiability:
    """Identifiability of a planned pose set (at the nominal geometry, Φ = 0); raises before
    any motion when it cannot work.

    Raises
    ------
    IdentificationError : too few poses (6 equations each, at least twice the unknowns wanted)
        or a rank-deficient Jacobian (names the parameters of the weakest direction).
    """
    Q = np.asarray(Q, float)
    n_free = int(free.sum())
    min_poses = int(np.ceil(2 * n_free / 6))
    if Q.shape[0] < min_poses:
        raise IdentificationError(
            f"too few poses: {Q.shape[0]} poses give {6 * Q.shape[0]} equations for {n_free} "
            f"parameters; at least {min_poses} poses are needed"
        )
    J = jacobian(Q, geometry, np.zeros(N_PARAMS), free)
    W = whitening(None, None, Q.shape[0])
    ident = identifiability(np.einsum("nij,njk->nik", W, J), tuple(np.array(NAMES)[free]))
    if ident.rank < n_free:
        combo = ", ".join(f"{k} ({v:+.2f})" for k, v in ident.weakest_direction.items())
        raise IdentificationError(
            f"rank-deficient pose set: rank {ident.rank} < {n_free} parameters "
            f"(condition number {ident.condition_number:.3g}); not separable: {combo}. "
            "Vary A, C and X, Y, Z more, or fix parameters"
        )
    return ident


@dataclass(frozen=True)
class IdentificationResult:
    """Identified Φ with standard deviations, residuals and identifiability."""

    method: str
    phi: np.ndarray  # full error vector, internal units
    std: np.ndarray  # full, internal units (0 for fixed/merged)
    covariance: np.ndarray  # (P_free, P_free) internal units
    free: np.ndarray
    iterations: int
    converged: bool
    n_poses: int
    sigma0_squared: float  # reduced chi-square of the whitened fit
    residual_rms_before: dict[str, float]
    residual_rms_after: dict[str, float]
    identifiability: Identifiability
    history: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "iterations": self.iterations, "converged": self.converged,
                "n_poses": self.n_poses, "sigma0_squared": self.sigma0_squared,
                "residual_rms_before": self.residual_rms_before,
                "residual_rms_after": self.residual_rms_after, "rank": self.identifiability.rank,
                "condition_number": self.identifiability.condition_number,
                "observability_o1": self.identifiability.observability_o1,
                "singular_values": self.identifiability.singular_values.tolist(),
                "residual_norm_history": self.history}

    def covariance_report(self) -> np.ndarray:
        """Covariance of the free parameters in reported units (mm, deg)."""
        f = TO_REPORT[self.free]
        return self.covariance * np.outer(f, f)


def _rms(E: np.ndarray) -> dict[str, float]:
    E = np.asarray(E, float)
    return {"position_um": float(np.sqrt(np.mean(np.sum(E[:, :3] ** 2, axis=1))) * 1e3),
            "orientation_deg": float(np.degrees(np.sqrt(np.mean(np.sum(E[:, 3:] ** 2, axis=1)))))}


def identify(Q: np.ndarray, T_measured: np.ndarray, geometry: PlatformGeometry, *,
             free: np.ndarray | None = None,
             covariance: np.ndarray | None = None, method: str = "gauss-newton",
             max_iterations: int = 50, q_sigma: np.ndarray | None = None) -> IdentificationResult:
    """Identify the error vector Φ from motor values and measured ``T_cam_target``.

    Parameters
    ----------
    Q : (N, 5) motor values (encoder read-backs) of the identification poses.
    T_measured : (N, 4, 4) measured target poses in the camera frame.
    geometry : the nominal geometry Φ_d.
    free : mask of parameters to identify (default :func:`free_mask`).
    covariance : (N, 6, 6) measurement covariance of ``[t (mm), r (rad)]`` per pose; when
        ``None`` the per-component scatter is estimated from a first unweighted fit.
    method : ``"gauss-newton"`` (Eq. 19–20) or ``"lm"`` (Levenberg–Marquardt).
    q_sigma : standard uncertainty of the motor values (x, y, z in mm; a, c in degrees); its
        effect ``J_Q·Σ_Q·J_Qᵀ`` is added to each pose's covariance (the model is evaluated at
        the encoder values, which scatter about where the axes are).

    Raises
    ------
    IdentificationError : too few poses or a rank-deficient Jacobian.
    """
    Q = np.asarray(Q, float)
    T_measured = np.asarray(T_measured, float)
    n = Q.shape[0]
    free = free_mask() if free is None else np.asarray(free, bool)
    phi = np.zeros(N_PARAMS)  # Φ_0 = Φ_d (Eq. 20)
    if method not in ("gauss-newton", "lm"):
        raise ValueError(f"method must be 'gauss-newton' or 'lm', got {method!r}")
    check_pose_set(Q, geometry, free)
    E0 = residuals(Q, T_measured, geometry, phi)

    if covariance is None:
        # first pass with a-priori weights, then weights from the scatter of its residuals
        first = _solve(
            Q, T_measured, geometry, phi, free, whitening(None, None, n), method, max_iterations
        )
        E1 = residuals(Q, T_measured, geometry, first[0])
        dof = max(n - int(np.ceil(free.sum() / 6)), 1)
        sigma = np.sqrt(np.sum(E1**2, axis=0) / dof)
        sigma = np.maximum(sigma, NOMINAL_SIGMA * 1e-3)
        W = whitening(None, sigma, n)
        phi = first[0]
    else:
        cov = np.asarray(covariance, float).reshape(n, 6, 6)
        if q_sigma is not None:
            cov = cov + motor_covariance(Q, geometry, phi, q_sigma)
        W = whitening(cov, None, n)
    phi, iterations, converged, history = _solve(
        Q, T_measured, geometry, phi, free, W, method, max_iterations
    )
    E = residuals(Q, T_measured, geometry, phi)
    J = jacobian(Q, geometry, phi, free)
    Jw = np.einsum("nij,njk->nik", W, J).reshape(6 * n, -1)
    Ew = np.einsum("nij,nj->ni", W, E).reshape(-1)
    dof = 6 * n - int(free.sum())
    s2 = float(Ew @ Ew / dof)
    cov_free = np.linalg.pinv(Jw.T @ Jw) * s2
    std = np.zeros(N_PARAMS)
    std[free] = np.sqrt(np.diag(cov_free))
    ident = identifiability(Jw.reshape(n, 6, -1), tuple(np.array(NAMES)[free]))
    return IdentificationResult(method=method, phi=phi, std=std, covariance=cov_free, free=free,
                                iterations=iterations, converged=converged, n_poses=n,
                                sigma0_squared=s2, residual_rms_before=_rms(E0),
                                residual_rms_after=_rms(E), identifiability=ident, history=history)


def _solve(Q, T_measured, geometry, phi, free, W, method, max_iterations, tol=1e-10):
    """Minimise the whitened pose residual over the free parameters from ``phi``."""
    phi = phi.copy()
    n = Q.shape[0]

    def white_res(p: np.ndarray) -> np.ndarray:
        return np.einsum("nij,nj->ni", W, residuals(Q, T_measured, geometry, p)).reshape(-1)

    history: list[float] = []
    if method == "lm":

        def fun(x: np.ndarray) -> np.ndarray:
            p = phi.copy()
            p[free] = x
            return white_res(p)

        def jac(x: np.ndarray) -> np.ndarray:
            p = phi.copy()
            p[free] = x
            # the residual S_a − F(Φ) falls as F rises: its Jacobian is −J
            return -np.einsum("nij,njk->nik", W, jacobian(Q, geometry, p, free)).reshape(6 * n, -1)

        sol = least_squares(
            fun, phi[free], jac=jac, method="lm", xtol=tol, ftol=tol, gtol=tol, max_nfev=max_iterations * 10
        )
        phi[free] = sol.x
        history = [float(np.linalg.norm(sol.fun))]
        return phi, int(sol.nfev), bool(sol.success), history

    norm_prev = float(np.linalg.norm(white_res(phi)))
    history.append(norm_prev)
    converged = False
    it = 0
    while it < max_iterations:
        it += 1
        J = np.einsum("nij,njk->nik", W, jacobian(Q, geometry, phi, free)).reshape(6 * n, -1)
        E = white_res(phi)
        # Eq. 19 with E = S_a − S_d = J·ΔΦ; lstsq is the numerically stable (JᵀJ)⁻¹JᵀE
        step = np.linalg.lstsq(J, E, rcond=None)[0]
        phi[free] += step  # Eq. 20: Φ_{j+1} = Φ_j + ΔΦ
        norm = float(np.linalg.norm(white_res(phi)))
        history.append(norm)
        small_step = np.all(np.abs(step) <= tol * 1e3 * np.maximum(1.0, np.abs(phi[free])))
        if abs(norm_prev - norm) <= tol * max(norm, 1.0) or small_step:
            converged = True
            break
        norm_prev = norm
    return phi, it, converged, history


def parameter_table(result: IdentificationResult, geometry: PlatformGeometry, *,
                    status: dict[str, str] | None = None,
                    truth: np.ndarray | None = None) -> list[dict[str, Any]]:
    """Every parameter of Φ as ``{"name", "nominal", "identified", "std", "true", "status"}``.

    Reported units are in the name (``E_B0A_deg``); mount translations are given as full values
    (nominal + error, ``T_Z_cam.t_z_mm`` nominal 200), everything else as errors (nominal 0).
    ``true`` is present only when the truth is known (simulated devices).
    """
    st = dict(default_status() if status is None else status)
    offsets = np.zeros(N_PARAMS)
    for prefix, T in (("T_Z_cam", geometry.T_Z_cam), ("T_C_target", geometry.T_C_target)):
        for k, axis in enumerate("xyz"):
            offsets[INDEX[f"{prefix}.t_{axis}"]] = T[k, 3]
    rows = []
    for i, p in enumerate(PARAMETERS):
        state = st[p.name] if st[p.name] != "identified" or result.free[i] else "fixed"
        row: dict[str, Any] = {
            "name": p.label,
            "nominal": float(offsets[i]),
            "identified": float(offsets[i] + result.phi[i] * TO_REPORT[i]),
            "std": float(result.std[i] * TO_REPORT[i]) if result.free[i] else 0.0,
            "status": state,
        }
        if truth is not None:
            row["true"] = float(offsets[i] + truth[i] * TO_REPORT[i])
        if state == "merged":
            row["merged_into"] = MERGED_INTO[p.name]
        rows.append(row)
    return rows
