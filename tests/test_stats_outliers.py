"""Chebyshev two-stage and Mahalanobis outlier detection."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from seeprobe.stats.outliers import (
    PolicyError,
    chebyshev_k,
    chebyshev_limits,
    chebyshev_mask,
    mahalanobis_mask,
    mahalanobis_threshold,
    parse_outlier_policy,
)


def seed_remove_outliers(data, pp1, pp2):
    """The seed report's function, verbatim but for layout (section 2.3.1) -- kept here only
    to show its defect; it is not part of seeprobe."""
    mu1 = np.mean(data)
    sigma1 = np.std(data)
    k = 1.0 / np.sqrt(pp1)
    odv1u = mu1 + k * sigma1
    odv1l = mu1 - k * sigma1
    new_data = data[np.where(data <= odv1u)[0]]
    new_data = new_data[np.where(new_data >= odv1l)[0]]
    mu2 = np.mean(new_data)
    sigma2 = np.std(new_data)
    k = 1.0 / np.sqrt(pp2)
    odv2u = mu2 + k * sigma2
    odv2l = mu2 - k * sigma2
    final_data = new_data[np.where(new_data <= odv2u)[0]]
    final_data = new_data[np.where(final_data >= odv2l)[0]]  # mask of one array, applied to another
    return final_data


def _bug_case():
    rng = np.random.default_rng(7)
    good = rng.normal(0.0, 0.01, 150)
    # index 0: a point that only stage 2 can catch; last: a gross outlier for stage 1
    return np.concatenate([[5.0], good, [100.0]]), good


def test_seed_code_keeps_the_outlier_it_found_and_drops_a_good_point():
    data, good = _bug_case()
    seed_kept = seed_remove_outliers(data, 0.1, 0.01)
    assert 5.0 in seed_kept  # the stage-2 outlier survives the seed's indexing
    assert good[-1] not in seed_kept  # and a good point is lost instead
    mask = chebyshev_mask(data, 0.1, 0.01)
    assert mask[0] and mask[-1]
    assert not mask[1:-1].any()
    np.testing.assert_array_equal(data[~mask], good)


def test_stage_two_judges_original_points_against_stage_one_estimates():
    x = np.array([0.0, 0.1, -0.1, 0.05, -0.05, 0.02, 1.0, 1.2])
    lo, hi = chebyshev_limits(x, 0.5, 0.01)
    k1, k2 = 1 / np.sqrt(0.5), 10.0
    inside = x[np.abs(x - x.mean()) <= k1 * x.std(ddof=1)]
    mu2, s2 = inside.mean(), inside.std(ddof=1)
    assert lo == pytest.approx(mu2 - k2 * s2)
    assert hi == pytest.approx(mu2 + k2 * s2)
    mask = chebyshev_mask(x, 0.5, 0.01)
    # 1.0 and 1.2 are trimmed in stage 1 but judged again in stage 2
    np.testing.assert_array_equal(mask, (x < lo) | (x > hi))


def test_unimodal_bound_is_vysochanskij_petunin():
    assert chebyshev_k(0.01) == pytest.approx(10.0)
    assert chebyshev_k(0.01, unimodal=True) == pytest.approx(2 / (3 * 0.1))
    # the unimodal bound is tighter, so it flags at least as much
    x = np.r_[np.random.default_rng(3).normal(size=40), 8.0]
    assert chebyshev_mask(x, 0.1, 0.01, unimodal=True).sum() >= chebyshev_mask(x, 0.1, 0.01).sum()
    assert chebyshev_mask(x, 0.1, 0.01, unimodal=True)[-1]


def test_nan_and_small_samples_are_not_flagged():
    assert not chebyshev_mask(np.array([1.0, np.nan, 100.0])).any()
    x = np.r_[np.zeros(10) + np.arange(10) * 1e-3, np.nan]
    assert not chebyshev_mask(x)[-1]


def test_mahalanobis_threshold_is_the_exact_beta_quantile():
    for n, p, a in [(20, 2, 0.01), (50, 3, 0.05), (8, 1, 0.1)]:
        beta = stats.beta.ppf(1 - a, p / 2, (n - p - 1) / 2)
        assert mahalanobis_threshold(n, p, a) == pytest.approx((n - 1) ** 2 / n * beta, rel=1e-9)


def test_mahalanobis_false_alarm_rate_matches_alpha():
    rng = np.random.default_rng(11)
    flagged = total = 0
    for _ in range(400):
        X = rng.multivariate_normal([0, 0, 0], np.diag([1, 4, 0.25]), size=20)
        mask, d2, thr = mahalanobis_mask(X, 0.05)
        flagged += mask.sum()
        total += mask.size
    assert flagged / total == pytest.approx(0.05, abs=0.01)


def test_mahalanobis_finds_a_planted_outlier_in_a_correlated_cloud():
    rng = np.random.default_rng(5)
    X = rng.multivariate_normal([0, 0], [[1, 0.95], [0.95, 1]], size=30)
    X[4] = [1.5, -1.5]  # inside each marginal, far against the correlation
    mask, _, _ = mahalanobis_mask(X, 0.01)
    assert mask[4]
    assert not chebyshev_mask(X[:, 0]).any() and not chebyshev_mask(X[:, 1]).any()


@pytest.mark.parametrize(
    "text, method",
    [("none", "none"), ("chebyshev:0.1,0.01", "chebyshev"), ("Chebyshev: 0.05, 0.001", "chebyshev"),
     ("chebyshev-unimodal:0.1,0.01", "chebyshev-unimodal"), ("mahalanobis:0.01", "mahalanobis")],
)
def test_policy_parsing(text, method):
    policy = parse_outlier_policy(text)
    assert policy.method == method
    assert parse_outlier_policy(policy.text) == policy


@pytest.mark.parametrize("text", ["", "grubbs", "chebyshev:0.1", "chebyshev:2,0.1",
                                  "chebyshev:0.01,0.1", "mahalanobis:0", "mahalanobis:x"])
def test_bad_policies_say_what_is_accepted(text):
    with pytest.raises(PolicyError, match="outlier policy"):
        parse_outlier_policy(text)
