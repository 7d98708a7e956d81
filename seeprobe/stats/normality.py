"""Normality tests: Shapiro-Wilk, Anderson-Darling, and a chi-squared goodness of fit done right.

The seed report's chi-squared test compares counts with pdf values, fixes five bins for twenty
points and never states its degrees of freedom. Here the expected count of a bin is
n [F(b) - F(a)] from the fitted normal CDF (outer bins open to +-inf so they sum to n), bins
are merged until every expected count is >= 5, and dof = bins - 1 - 2 (mu and sigma are
estimated). With so few bins that dof < 1 the test is not done and says why. With equiprobable
bins the p-value is a parametric-bootstrap (Monte-Carlo) one: the statistic's law under H0
with mu, sigma estimated does not depend on them, so it is simulated once per n; the
asymptotic chi2(k - 3) law is liberal at small n (type-I rate 9-11 % at n = 20, alpha 0.05).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import special, stats
from statsmodels.stats.diagnostic import normal_ad

__all__ = ["NormalityResult", "TestValue", "anderson_darling", "chi2_normality", "merge_bins",
           "normality", "shapiro_wilk"]

#: Below these sizes a test is not computed (Shapiro-Wilk needs 3; the Anderson-Darling
#: p-value tables of Stephens start at n = 8).
MIN_N_SHAPIRO = 3
MIN_N_ANDERSON = 8
MIN_EXPECTED = 5.0
#: Simulated samples of the chi-squared statistic's null law (Monte-Carlo p-value), and the
#: largest n simulated (beyond it the asymptotic law holds: size 4.6 % at n = 100 already).
MC_DRAWS = 9999
MC_MAX_N = 500


@dataclass(frozen=True)
class TestValue:
    """One test's outcome; ``statistic`` and ``pvalue`` are None when it was not computed."""

    statistic: float | None
    pvalue: float | None
    dof: int | None = None
    note: str | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d: dict = {"statistic": self.statistic, "pvalue": self.pvalue}
        if self.dof is not None or "bins" in self.extra:
            d["dof"] = self.dof
        d.update(self.extra)
        if self.note:
            d["note"] = self.note
        return d


def _not_done(note: str, **extra) -> TestValue:
    return TestValue(None, None, note=note, extra=extra)


def _finite(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x[np.isfinite(x)]


def _untestable(x: np.ndarray, min_n: int, few: str = "too few points") -> str | None:
    """Why the finite values ``x`` cannot be tested (fewer than ``min_n``, or no spread)."""
    if x.size < min_n:
        return f"n = {x.size} < {min_n}: {few}"
    if float(np.ptp(x)) <= 1e-12 * max(1.0, float(np.max(np.abs(x)))):
        return "constant values: no spread to test"
    return None


def shapiro_wilk(x: np.ndarray) -> TestValue:
    """Shapiro-Wilk W and p-value (scipy.stats.shapiro); the first choice for n around 20."""
    x = _finite(x)
    if why := _untestable(x, MIN_N_SHAPIRO):
        return _not_done(why)
    r = stats.shapiro(x)
    return TestValue(float(r.statistic), float(r.pvalue))


def anderson_darling(x: np.ndarray) -> TestValue:
    """Anderson-Darling A^2 for a normal with estimated mu and sigma.

    The p-value is Stephens' / D'Agostino's formula for the size-corrected statistic
    A^2 (1 + 0.75/n + 2.25/n^2) (statsmodels.stats.diagnostic.normal_ad), valid over the
    whole range, unlike the table interpolation that clips at 0.15.
    """
    x = _finite(x)
    if why := _untestable(x, MIN_N_ANDERSON, "too few points for the A^2 law"):
        return _not_done(why)
    statistic, pvalue = normal_ad(x)
    return TestValue(float(statistic), float(pvalue))


def merge_bins(observed: np.ndarray, expected: np.ndarray):
    """Merge adjacent bins until every expected count is >= :data:`MIN_EXPECTED`.

    Sweeps from the left, closing a bin once it holds enough; a short remainder at the right
    end joins its left neighbour. Returns (observed, expected) of the merged bins.
    """
    obs_out: list[float] = []
    exp_out: list[float] = []
    o_acc = e_acc = 0.0
    for o, e in zip(observed, expected, strict=True):
        o_acc += float(o)
        e_acc += float(e)
        if e_acc >= MIN_EXPECTED * (1 - 1e-9):  # n/k equiprobable counts are 5 up to rounding
            obs_out.append(o_acc)
            exp_out.append(e_acc)
            o_acc = e_acc = 0.0
    if e_acc > 0 or o_acc > 0:
        if exp_out:
            obs_out[-1] += o_acc
            exp_out[-1] += e_acc
        else:
            obs_out.append(o_acc)
            exp_out.append(e_acc)
    return np.array(obs_out), np.array(exp_out)


def _equiprobable_statistic(z: np.ndarray, inner: np.ndarray, expected: float) -> np.ndarray:
    """Pearson's statistic of rows of standardised samples ``z`` (m, n) over the bins cut
    at ``inner`` (standard-normal quantiles), each expecting ``expected`` points."""
    m, k = z.shape[0], inner.size + 1
    idx = np.searchsorted(inner, z, side="right")  # bin of each point, as np.histogram
    flat = idx + np.arange(m)[:, None] * k
    counts = np.bincount(flat.ravel(), minlength=m * k).reshape(m, k)
    return np.sum((counts - expected) ** 2 / expected, axis=1)


@lru_cache(maxsize=64)
def _null_statistics(n: int, k: int) -> np.ndarray:
    """Sorted statistics of :data:`MC_DRAWS` normal samples of size n (mu, sigma estimated),
    equiprobable k bins; seeded by (n, k) so the p-value of a sample is reproducible. With
    k <= n / 5 every bin expects n / k >= 5 points: none is merged."""
    rng = np.random.default_rng([20240, n, k])
    inner = stats.norm.ppf(np.arange(1, k) / k)
    out = np.empty(MC_DRAWS)
    step = max(1, 200_000 // n)
    for i in range(0, MC_DRAWS, step):
        x = rng.standard_normal((min(step, MC_DRAWS - i), n))
        z = (x - x.mean(axis=1, keepdims=True)) / x.std(axis=1, ddof=1, keepdims=True)
        out[i:i + len(x)] = _equiprobable_statistic(z, inner, n / k)
    return np.sort(out)


def chi2_normality(x: np.ndarray, bins: int | np.ndarray | None = None) -> TestValue:
    """Chi-squared goodness of fit to a normal with mu and sigma (ddof=1) estimated.

    Parameters
    ----------
    x : the values (NaNs ignored).
    bins : None for equiprobable bins under the fitted normal, as many as keep every
        expected count >= 5 (at most about 2 n^0.4, Mann & Wald's order); an int for that
        many equal-width bins over the data range; or explicit inner+outer edges. Outer
        bins are always open to -inf/+inf, and bins are merged to expected counts >= 5.

    Notes
    -----
    With mu and sigma estimated from the ungrouped data the statistic lies between
    chi2(k-3) and chi2(k-1) (Chernoff & Lehmann 1954), and at small n the chi2(k-3)
    p-value is liberal (type-I 9-11 % at n = 20). With equiprobable bins (the default) and
    n <= :data:`MC_MAX_N` the p-value is therefore the Monte-Carlo one,
    (1 + #{T* >= T}) / (M + 1) over M = :data:`MC_DRAWS` simulated normal samples of the same
    n (exact size up to the Monte-Carlo error; ``"pvalue_method": "monte-carlo"``); else
    the asymptotic chi2(k - 3) one (``"asymptotic"``).
    """
    x = _finite(x)
    n = x.size
    if why := _untestable(x, 3):
        return _not_done(why, bins=0)
    mu, sigma = float(np.mean(x)), float(np.std(x, ddof=1))
    # scipy.special.ndtr(i) directly: freezing stats.norm costs milliseconds per call
    if bins is None:
        k = int(min(n // MIN_EXPECTED, max(1, math.ceil(2 * n**0.4))))
        k = max(k, 1)
        inner = mu + sigma * special.ndtri(np.arange(1, k) / k)
    elif np.ndim(bins) == 0:
        k = int(bins)
        if k < 1:
            raise ValueError("bins must be >= 1")
        inner = np.linspace(x.min(), x.max(), k + 1)[1:-1]
    else:
        inner = np.asarray(bins, dtype=float)[1:-1]
    edges = np.concatenate([[-np.inf], inner, [np.inf]])
    observed = np.histogram(x, bins=edges)[0].astype(float)
    expected = n * np.diff(special.ndtr((edges - mu) / sigma))
    obs_m, exp_m = merge_bins(observed, expected)
    k_used = obs_m.size
    dof = k_used - 1 - 2
    if dof < 1:
        return TestValue(
            None,
            None,
            dof=None,
            note=f"n = {n}: only {k_used} bin(s) with expected count >= 5, dof = {dof} < 1;"
            " the chi-squared test cannot be done (use Shapiro-Wilk)",
            extra={"bins": int(k_used)},
        )
    statistic = float(np.sum((obs_m - exp_m) ** 2 / exp_m))  # Pearson, as stats.chisquare
    p_asymptotic = float(special.chdtrc(dof, statistic))
    extra = {"bins": int(k_used), "pvalue_method": "asymptotic"}
    pvalue = p_asymptotic
    if bins is None and n <= MC_MAX_N:
        null = _null_statistics(n, k)
        exceed = null.size - np.searchsorted(null, statistic * (1 - 1e-12))
        pvalue = float((1 + exceed) / (null.size + 1))
        extra = {"bins": int(k_used), "pvalue_method": "monte-carlo",
                 "pvalue_asymptotic": p_asymptotic, "draws": int(null.size)}
    return TestValue(statistic, pvalue, dof=int(dof), extra=extra)


@dataclass(frozen=True)
class NormalityResult:
    """The three tests of one variable."""

    shapiro: TestValue
    anderson: TestValue
    chi2: TestValue

    def to_dict(self) -> dict:
        return {"shapiro": self.shapiro.to_dict(), "anderson": self.anderson.to_dict(),
                "chi2": self.chi2.to_dict()}


def normality(x: np.ndarray) -> NormalityResult:
    """Shapiro-Wilk, Anderson-Darling and chi-squared for one variable."""
    return NormalityResult(shapiro_wilk(x), anderson_darling(x), chi2_normality(x))
