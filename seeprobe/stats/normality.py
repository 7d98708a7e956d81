"""Normality tests: Shapiro-Wilk, Anderson-Darling, and a chi-squared goodness of fit done right.

The seed report's chi-squared test compares counts with pdf values, fixes five bins for twenty
points and never states its degrees of freedom. Here the expected count of a bin is
n [F(b) - F(a)] from the fitted normal CDF (outer bins open to +-inf so they sum to n), bins
are merged until every expected count is >= 5, and dof = bins - 1 - 2 (mu and sigma are
estimated). With so few bins that dof < 1 the test is not done and says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats
from statsmodels.stats.diagnostic import normal_ad

__all__ = [
    "NormalityResult",
    "TestValue",
    "anderson_darling",
    "chi2_normality",
    "merge_bins",
    "normality",
    "shapiro_wilk",
]

#: Below these sizes a test is not computed (Shapiro-Wilk needs 3; the Anderson-Darling
#: p-value tables of Stephens start at n = 8).
MIN_N_SHAPIRO = 3
MIN_N_ANDERSON = 8
MIN_EXPECTED = 5.0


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


def _constant(x: np.ndarray) -> bool:
    return x.size > 0 and float(np.ptp(x)) <= 1e-12 * max(1.0, float(np.max(np.abs(x))))


def shapiro_wilk(x: np.ndarray) -> TestValue:
    """Shapiro-Wilk W and p-value (scipy.stats.shapiro); the first choice for n around 20."""
    x = _finite(x)
    if x.size < MIN_N_SHAPIRO:
        return _not_done(f"n = {x.size} < {MIN_N_SHAPIRO}: too few points")
    if _constant(x):
        return _not_done("constant values: no spread to test")
    r = stats.shapiro(x)
    return TestValue(float(r.statistic), float(r.pvalue))


def anderson_darling(x: np.ndarray) -> TestValue:
    """Anderson-Darling A^2 for a normal with estimated mu and sigma.

    The p-value is Stephens' / D'Agostino's formula for the size-corrected statistic
    A^2 (1 + 0.75/n + 2.25/n^2) (statsmodels.stats.diagnostic.normal_ad), valid over the
    whole range, unlike the table interpolation that clips at 0.15.
    """
    x = _finite(x)
    if x.size < MIN_N_ANDERSON:
        return _not_done(f"n = {x.size} < {MIN_N_ANDERSON}: too few points for the A^2 law")
    if _constant(x):
        return _not_done("constant values: no spread to test")
    statistic, pvalue = normal_ad(x)
    return TestValue(float(statistic), float(pvalue))


def merge_bins(observed: np.ndarray, expected: np.ndarray, minimum: float = MIN_EXPECTED):
    """Merge adjacent bins until every expected count is >= ``minimum``.

    Sweeps from the left, closing a bin once it holds enough; a short remainder at the right
    end joins its left neighbour. Returns (observed, expected) of the merged bins.
    """
    obs_out: list[float] = []
    exp_out: list[float] = []
    o_acc = e_acc = 0.0
    for o, e in zip(observed, expected, strict=True):
        o_acc += float(o)
        e_acc += float(e)
        if e_acc >= minimum * (1 - 1e-9):  # n/k equiprobable counts are 5 up to rounding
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
    chi2(k-3) and chi2(k-1) (Chernoff & Lehmann 1954); dof = k - 3 is the usual, slightly
    liberal, choice and is stated.
    """
    x = _finite(x)
    n = x.size
    if n < 3:
        return _not_done(f"n = {n} < 3: too few points", bins=0)
    if _constant(x):
        return _not_done("constant values: no spread to test", bins=0)
    mu, sigma = float(np.mean(x)), float(np.std(x, ddof=1))
    dist = stats.norm(mu, sigma)
    if bins is None:
        k = int(min(n // MIN_EXPECTED, max(1, math.ceil(2 * n**0.4))))
        k = max(k, 1)
        inner = dist.ppf(np.arange(1, k) / k)
    elif np.ndim(bins) == 0:
        k = int(bins)
        if k < 1:
            raise ValueError("bins must be >= 1")
        inner = np.linspace(x.min(), x.max(), k + 1)[1:-1]
    else:
        inner = np.asarray(bins, dtype=float)[1:-1]
    edges = np.concatenate([[-np.inf], inner, [np.inf]])
    observed = np.histogram(x, bins=edges)[0].astype(float)
    expected = n * np.diff(dist.cdf(edges))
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
    r = stats.chisquare(obs_m, exp_m, ddof=2)
    return TestValue(float(r.statistic), float(r.pvalue), dof=int(dof),
                     extra={"bins": int(k_used)})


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
