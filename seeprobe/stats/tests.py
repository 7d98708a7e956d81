"""Hypothesis tests: Welch's t with Bonett's effect size, Hedges' g, Holm's correction, Hotelling's T^2.

Decision rule everywhere: reject H0 iff p <= alpha (the seed report inverts it).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import stats
from statsmodels.stats.multitest import multipletests

__all__ = ["EffectSize", "HotellingResult", "WelchResult", "bonett_d", "holm",
           "hotelling_one_sample", "welch_satterthwaite_df", "welch_test"]


def _finite(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x[np.isfinite(x)]


@dataclass(frozen=True)
class EffectSize:
    """A standardised mean difference with its CI at ``level``."""

    estimator: str
    d: float | None
    ci_low: float | None
    ci_high: float | None
    level: float


BONETT = "bonett-d (unweighted-variance standardiser, Bonett 2008)"


def bonett_d(a, b, level: float = 0.95) -> EffectSize:
    """Bonett's standardised mean difference, for unequal variances (as Welch's test).

    delta = (mu_a - mu_b) / sqrt((sigma_a^2 + sigma_b^2) / 2), estimated with the sample
    variances and the small-sample correction (1 - 3 / (4 (n_a + n_b) - 9)); its variance
    var(d) = d^2 (s_a^4/(n_a-1) + s_b^4/(n_b-1)) / (8 s^4) + (s_a^2/(n_a-1) + s_b^2/(n_b-1)) / s^2,
    s^2 = (s_a^2 + s_b^2)/2, and the CI is d +- z_{(1+level)/2} sqrt(var) (D. G. Bonett,
    "Confidence intervals for standardized linear contrasts of means", Psychological Methods
    13(2), 99-109, 2008, eq. 5 and 7 for two groups). None where a group has n < 2 or both
    variances are zero.

    Examples
    --------
    >>> r = bonett_d([1.0, 2, 3, 4, 5], [3.0, 4, 5, 6, 7])
    >>> round(r.d, 3)
    -1.143
    """
    a, b = _finite(a), _finite(b)
    na, nb = a.size, b.size
    if na < 2 or nb < 2:
        return EffectSize(BONETT, None, None, None, level)
    va, vb = float(np.var(a, ddof=1)), float(np.var(b, ddof=1))
    s2 = (va + vb) / 2
    if not s2 > 0:
        return EffectSize(BONETT, None, None, None, level)
    with np.errstate(over="ignore"):
        d_raw = (float(np.mean(a)) - float(np.mean(b))) / math.sqrt(s2)
    if not math.isfinite(d_raw):
        return EffectSize(BONETT, None, None, None, level)
    wa, wb = va / s2, vb / s2  # in [0, 2]: no squares of huge variances
    var = (d_raw**2 * (wa**2 / (na - 1) + wb**2 / (nb - 1)) / 8
           + (wa / (na - 1) + wb / (nb - 1)))
    d = d_raw * (1 - 3 / (4 * (na + nb) - 9))
    z = float(stats.norm.ppf(0.5 + level / 2))
    half = z * math.sqrt(var)
    return EffectSize(BONETT, d, d - half, d + half, level)


def welch_satterthwaite_df(variances, dofs) -> float:
    """nu_eff = (sum v_i)^2 / sum(v_i^2 / nu_i); an infinite nu_i contributes nothing."""
    v = np.asarray(variances, dtype=float)
    nu = np.asarray(dofs, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        num = float(np.sum(v) ** 2)
        den = float(np.sum(np.where(np.isinf(nu), 0.0, v**2 / np.where(np.isinf(nu), 1.0, nu))))
    if not (math.isfinite(num) and math.isfinite(den)):
        return math.nan
    if den == 0.0:
        return math.inf if num > 0 else math.nan
    return num / den


@dataclass(frozen=True)
class WelchResult:
    """Welch's two-sample t test (unequal variances)."""

    t: float | None
    df: float | None
    pvalue: float | None
    mean_difference: float | None
    n_a: int
    n_b: int
    effect: EffectSize
    note: str | None = None


def welch_test(a, b, level: float = 0.95) -> WelchResult:
    """Welch's t (scipy.stats.ttest_ind, equal_var=False) with Welch-Satterthwaite df, and
    Bonett's effect size with its CI at ``level`` (= 1 - alpha of the test decisions).

    Not computed (None, with a note) when a group has n < 2 or both variances are zero.
    """
    a, b = _finite(a), _finite(b)
    na, nb = a.size, b.size
    g = bonett_d(a, b, level)
    if na < 2 or nb < 2:
        return WelchResult(None, None, None, None, na, nb, g, note="n < 2 in a group")
    va, vb = np.var(a, ddof=1) / na, np.var(b, ddof=1) / nb
    diff = float(np.mean(a) - np.mean(b))
    if va + vb <= 0:
        return WelchResult(None, None, None, diff, na, nb, g, note="both groups constant")
    with warnings.catch_warnings():  # one constant group is fine for Welch; scipy warns
        warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
        r = stats.ttest_ind(a, b, equal_var=False)
    df = welch_satterthwaite_df([va, vb], [na - 1, nb - 1])
    return WelchResult(float(r.statistic), float(df), float(r.pvalue), diff, na, nb, g)


def holm(pvalues, alpha: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Holm's step-down correction over one family (statsmodels multipletests).

    Returns (adjusted p-values, reject) where reject = adjusted p <= alpha. None/NaN
    p-values stay NaN and are not part of the family.
    """
    p = np.asarray([math.nan if v is None else v for v in pvalues], dtype=float)
    adjusted = np.full(p.shape, math.nan)
    reject = np.zeros(p.shape, dtype=bool)
    ok = np.isfinite(p)
    if ok.any():
        rej, adj, _, _ = multipletests(p[ok], alpha=alpha, method="holm")
        adjusted[ok] = adj
        reject[ok] = adj <= alpha
    return adjusted, reject


@dataclass(frozen=True)
class HotellingResult:
    """One-sample Hotelling T^2 test of H0: mean vector = mu0."""

    variables: tuple[str, ...]
    n: int
    t2: float | None
    f: float | None
    df1: int
    df2: int
    pvalue: float | None
    reject: bool | None
    alpha: float
    note: str | None = None

    def to_dict(self) -> dict:
        d = {"variables": list(self.variables), "n": self.n, "t2": self.t2, "f": self.f,
             "df1": self.df1, "df2": self.df2, "pvalue": self.pvalue, "reject": self.reject,
             "alpha": self.alpha}
        if self.note:
            d["note"] = self.note
        return d


def hotelling_one_sample(X, mu0, alpha: float = 0.05,
                         variables: tuple[str, ...] = ()) -> HotellingResult:
    """T^2 = n (xbar - mu0)' S^-1 (xbar - mu0); F = (n - p) / (p (n - 1)) T^2 ~ F(p, n - p).

    Not computed when n <= p or the covariance is singular (a constant variable).
    """
    X = np.asarray(X, dtype=float)
    if X.ndim == 1:
        X = X[:, None]
    X = X[np.all(np.isfinite(X), axis=1)]
    n, p = X.shape
    mu0 = np.asarray(mu0, dtype=float).reshape(p)
    variables = tuple(variables) or tuple(f"v{i}" for i in range(p))
    if n <= p:
        return HotellingResult(variables, n, None, None, p, n - p, None, None, alpha,
                               note=f"n = {n} <= p = {p}: too few samples")
    S = np.atleast_2d(np.cov(X, rowvar=False, ddof=1))
    if np.linalg.matrix_rank(S) < p:
        return HotellingResult(variables, n, None, None, p, n - p, None, None, alpha,
                               note="singular covariance (a constant variable)")
    diff = X.mean(axis=0) - mu0
    t2 = float(n * diff @ np.linalg.solve(S, diff))
    f = (n - p) / (p * (n - 1)) * t2
    pvalue = float(stats.f.sf(f, p, n - p))
    return HotellingResult(variables, n, t2, f, p, n - p, pvalue, pvalue <= alpha, alpha)
