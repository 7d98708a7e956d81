"""PCA of a pose scatter and its confidence / prediction ellipses (ellipsoids in 3-D).

An ellipse drawn at n_std = 2 standard deviations along the principal axes holds
chi2.cdf(4, 2) = 86.5 % of a 2-D normal, not 95 %. The regions here use the right quantiles:

- ``prediction``: where the NEXT sample falls with probability ``level`` when mean and
  covariance are estimated from n samples -- r^2 = p (n-1)(n+1) / (n (n-p)) F_{p,n-p}(level);
- ``confidence``: where the TRUE MEAN lies -- r^2 = p (n-1) / (n (n-p)) F_{p,n-p}(level);
- ``coverage``: the population region for known mean and covariance -- r^2 = chi2_p(level).

r^2 is the squared Mahalanobis radius with the sample covariance (ddof=1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["Ellipse", "PCAResult", "ellipse_radius2", "pca", "scatter_ellipse"]


@dataclass(frozen=True)
class PCAResult:
    """Principal axes of a scatter (covariance with ddof=1)."""

    variables: tuple[str, ...]
    n: int
    mean: tuple[float, ...]
    variances: tuple[float, ...]  # eigenvalues, descending
    components: tuple[tuple[float, ...], ...]  # rows = unit principal directions
    explained_ratio: tuple[float, ...]

    def to_dict(self) -> dict:
        return {"variables": list(self.variables), "n": self.n, "mean": list(self.mean),
                "variances": list(self.variances), "std": [math.sqrt(max(v, 0.0))
                                                            for v in self.variances],
                "components": [list(c) for c in self.components],
                "explained_ratio": list(self.explained_ratio)}


def pca(X, variables: tuple[str, ...] = ()) -> PCAResult:
    """Eigen-decomposition of the sample covariance; component signs fixed (largest entry > 0)."""
    X = np.asarray(X, dtype=float)
    X = X[np.all(np.isfinite(X), axis=1)]
    n, p = X.shape
    if n < 2:
        raise ValueError("PCA needs at least 2 samples")
    S = np.atleast_2d(np.cov(X, rowvar=False, ddof=1))
    w, V = np.linalg.eigh(S)
    order = np.argsort(w)[::-1]
    w, V = np.clip(w[order], 0.0, None), V[:, order]
    for i in range(p):  # deterministic sign
        if V[np.argmax(np.abs(V[:, i])), i] < 0:
            V[:, i] = -V[:, i]
    total = float(np.sum(w))
    ratio = tuple(float(v / total) if total > 0 else math.nan for v in w)
    return PCAResult(tuple(variables) or tuple(f"v{i}" for i in range(p)), n,
                     tuple(map(float, X.mean(axis=0))), tuple(map(float, w)),
                     tuple(tuple(map(float, V[:, i])) for i in range(p)), ratio)


def ellipse_radius2(n: int, p: int, level: float = 0.95, kind: str = "prediction") -> float:
    """Squared Mahalanobis radius of a ``kind`` region (see module docstring)."""
    if kind == "coverage":
        return float(stats.chi2.ppf(level, p))
    if n <= p:
        return math.nan
    f = float(stats.f.ppf(level, p, n - p))
    if kind == "prediction":
        return p * (n - 1) * (n + 1) / (n * (n - p)) * f
    if kind == "confidence":
        return p * (n - 1) / (n * (n - p)) * f
    raise ValueError(f"unknown ellipse kind {kind!r} (prediction, confidence, coverage)")


@dataclass(frozen=True)
class Ellipse:
    """A region centre + principal semi-axes (same units as the variables)."""

    kind: str
    level: float
    centre: tuple[float, ...]
    semi_axes: tuple[float, ...]
    axes: tuple[tuple[float, ...], ...]  # unit directions of the semi-axes
    radius2: float
    angle_deg: float | None  # 2-D: angle of the major axis from the first variable's axis

    def contains(self, points) -> np.ndarray:
        """True for points inside the region."""
        P = np.atleast_2d(np.asarray(points, dtype=float)) - np.asarray(self.centre)
        A = np.asarray(self.axes)
        s = np.asarray(self.semi_axes)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.sum(((P @ A.T) / s) ** 2, axis=1)
        return q <= 1.0

    def to_dict(self) -> dict:
        return {"kind": self.kind, "level": self.level, "centre": list(self.centre),
                "semi_axes": list(self.semi_axes), "axes": [list(a) for a in self.axes],
                "radius2": self.radius2, "angle_deg": self.angle_deg}


def scatter_ellipse(X, level: float = 0.95, kind: str = "prediction") -> Ellipse:
    """The ``kind`` region of a 2-D or 3-D scatter at probability ``level``."""
    X = np.asarray(X, dtype=float)
    X = X[np.all(np.isfinite(X), axis=1)]
    n, p = X.shape
    r2 = ellipse_radius2(n, p, level, kind)
    res = pca(X)
    semi = tuple(math.sqrt(max(v, 0.0) * r2) if math.isfinite(r2) else math.nan
                 for v in res.variances)
    angle = None
    if p == 2:
        c = res.components[0]
        angle = math.degrees(math.atan2(c[1], c[0]))
    return Ellipse(kind, level, res.mean, semi, res.components, r2, angle)
