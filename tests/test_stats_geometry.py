"""PCA ellipses, circular statistics, ISO 9283 / 5725 / GUM metrics, ISO 230-2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from seeprobe.stats.circular import (
    circular_mean_deg,
    circular_sample_std_deg,
    wrap_deg,
)
from seeprobe.stats.iso230_2 import iso230_2
from seeprobe.stats.metrics import gum_uncertainty, iso5725, iso9283, seed_accuracy, seed_precision
from seeprobe.stats.pca import ellipse_radius2, pca, scatter_ellipse
from seeprobe.stats.table import parse_psi_iso230


# -- PCA and ellipses -------------------------------------------------------------------
def test_pca_matches_numpy_eigen_decomposition():
    X = np.random.default_rng(0).multivariate_normal([0, 0], [[4, 1.5], [1.5, 1]], 50)
    res = pca(X)
    w = np.linalg.eigvalsh(np.cov(X, rowvar=False))
    np.testing.assert_allclose(res.variances, w[::-1])
    assert sum(res.explained_ratio) == pytest.approx(1.0)


def test_two_sigma_ellipse_holds_86_percent_not_95():
    assert stats.chi2.cdf(4.0, 2) == pytest.approx(0.8647, abs=1e-4)
    assert ellipse_radius2(10**6, 2, 0.95, "coverage") == pytest.approx(stats.chi2.ppf(0.95, 2))
    assert ellipse_radius2(10**6, 2, 0.95, "coverage") > 4.0


@pytest.mark.parametrize("p", [2, 3])
def test_prediction_and_confidence_regions_cover_95_percent(p):
    rng = np.random.default_rng(100 + p)
    A = rng.normal(size=(p, p))
    cov = A @ A.T + np.eye(p)
    trials, n = 2000, 20
    pred = conf = naive = 0
    for _ in range(trials):
        X = rng.multivariate_normal(np.zeros(p), cov, n + 1)
        pred += scatter_ellipse(X[:n], 0.95, "prediction").contains(X[n])[0]
        conf += scatter_ellipse(X[:n], 0.95, "confidence").contains(np.zeros(p))[0]
        naive += scatter_ellipse(X[:n], 0.95, "coverage").contains(X[n])[0]
    assert pred / trials == pytest.approx(0.95, abs=0.015)
    assert conf / trials == pytest.approx(0.95, abs=0.015)
    assert naive / trials < 0.94  # chi2 with estimated covariance undercovers at n = 20


# -- circular -----------------------------------------------------------------------------
def test_headings_across_180_do_not_average_to_zero():
    theta = np.array([179.0, -179.0, 178.0, -178.0, 180.0])
    assert abs(circular_mean_deg(theta)) == pytest.approx(180.0, abs=1e-9)
    assert np.mean(theta) == pytest.approx(36.0)  # what a linear mean would say
    dev = np.array([-1.0, 1.0, -2.0, 2.0, 0.0])
    assert circular_sample_std_deg(theta) == pytest.approx(np.std(dev, ddof=1))
    assert circular_mean_deg(np.array([10.0, 20.0])) == pytest.approx(
        math.degrees(stats.circmean(np.radians([10.0, 20.0]))))


def test_wrap_deg_range():
    np.testing.assert_allclose(wrap_deg(np.array([180.0, -180.0, 540.0, 190.0, -190.0])),
                               [180.0, 180.0, 180.0, -170.0, 170.0])


# -- metrics ------------------------------------------------------------------------------
def test_seed_definitions_and_their_undefined_cases():
    assert seed_accuracy(540.0, 520.0) == pytest.approx(20 / 540)
    assert seed_accuracy(0.0, 1.0) is None
    assert seed_precision(0.5) == 2.0 and seed_precision(0.0) is None


def test_iso9283_worked_example():
    P = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, -2.0, 0.0]])
    res = iso9283(P + [100, 200, 0], ("x_mm", "y_mm", "z_mm"), [99.0, 201.0, 0.0],
                  orientations=np.array([[1.0], [-1.0], [2.0], [-2.0]]),
                  orientation_variables=("theta_deg",), nominal_orientation=[0.5])
    assert res.AP == {"x_mm": 1.0, "y_mm": -1.0, "z_mm": 0.0}
    assert res.AP_P == pytest.approx(math.sqrt(2))
    l = np.array([1.0, 1.0, 2.0, 2.0])
    assert res.l_mean == pytest.approx(1.5)
    assert res.RP_l == pytest.approx(1.5 + 3 * np.std(l, ddof=1))
    assert res.AP_orientation["theta_deg"] == pytest.approx(-0.5)
    assert res.RP_orientation["theta_deg"] == pytest.approx(3 * np.std([1, -1, 2, -2], ddof=1))


def test_iso5725_bias_interval_and_repeatability_limit():
    x = np.array([10.1, 10.3, 9.9, 10.2, 10.0, 10.4])
    res = iso5725(x, 10.0)
    s = x.std(ddof=1)
    half = stats.t.ppf(0.975, 5) * s / math.sqrt(6)
    assert res.bias == pytest.approx(x.mean() - 10)
    assert res.bias_ci == pytest.approx((res.bias - half, res.bias + half))
    assert res.r_limit == pytest.approx(2.77 * s, rel=1e-3)
    assert res.bias_significant == (res.bias_ci[0] > 0)


def test_gum_type_a_and_type_b():
    x = np.array([5.01, 5.03, 4.98, 5.00, 5.02, 4.99, 5.01, 5.00])
    res = gum_uncertainty(x, unit="mm")
    u_a = x.std(ddof=1) / math.sqrt(8)
    assert res.u == pytest.approx(u_a) and res.nu_eff == pytest.approx(7)
    assert res.k == pytest.approx(stats.t.ppf(0.975, 7))
    assert res.U == pytest.approx(res.k * u_a)
    assert res.statement.startswith("(5.") and "mm, k = 2.36, ν = 7.0" in res.statement
    # the per-sample random u is already in the scatter: not added again (DESIGN.md)
    res_r = gum_uncertainty(x, instrument_u=np.full(8, 0.01), unit="mm")
    assert res_r.u == pytest.approx(u_a) and res_r.instrument_u_rms == pytest.approx(0.01)
    # a systematic component (us_) does not average and enters as type B, nu = inf
    res_b = gum_uncertainty(x, unit="mm", systematic=[("camera", 0.01)])
    u_c = math.sqrt(u_a**2 + 0.01**2)
    assert res_b.u == pytest.approx(u_c)
    rows = res_b.to_dict()["budget"]
    assert [(r["type"], r["averages"], r["nu"]) for r in rows] == [("A", True, 7.0),
                                                                  ("B", False, None)]
    assert rows[1]["contribution"] == pytest.approx(0.01)
    assert res_b.nu_eff == pytest.approx(u_c**4 / (u_a**4 / 7))
    assert res_b.k == pytest.approx(stats.t.ppf(0.975, res_b.nu_eff))
    assert gum_uncertainty([1.0]).U is None


# -- ISO 230-2 ----------------------------------------------------------------------------
def _psi_arrays(path):
    table = parse_psi_iso230(path.read_text(), str(path))
    return table


def test_psi_file_worked_case(shared_dir):
    path = shared_dir / "data/psi-iso230-2/report.md_ISO230.dat"
    table = _psi_arrays(path)
    assert len(table) == 50 and table["target_mm"].nunique() == 5
    res = iso230_2(table["target_mm"], table["direction"], table["actual_mm"])
    # independent computation: 5 x 5 arrays of deviations, axis = cycle
    targets = np.array([-10, -4.88, 0.24, 5.36, 10.48])
    up = np.array([table[(table.target_mm == t) & (table.direction == "up")].sort_values(
        "cycle")["actual_mm"].to_numpy() - t for t in targets])
    dn = np.array([table[(table.target_mm == t) & (table.direction == "down")].sort_values(
        "cycle")["actual_mm"].to_numpy() - t for t in targets])
    mu, md = up.mean(1), dn.mean(1)
    su, sd = up.std(1, ddof=1), dn.std(1, ddof=1)
    B = mu - md
    assert res.B == pytest.approx(np.abs(B).max(), abs=1e-12)
    assert res.B_mean == pytest.approx(B.mean(), abs=1e-12)
    assert res.R_up == pytest.approx(4 * su.max())
    assert res.R_down == pytest.approx(4 * sd.max())
    assert res.R == pytest.approx(np.maximum(2 * su + 2 * sd + np.abs(B),
                                                np.maximum(4 * su, 4 * sd)).max())
    assert res.E == pytest.approx(max(mu.max(), md.max()) - min(mu.min(), md.min()))
    assert res.M == pytest.approx(((mu + md) / 2).max() - ((mu + md) / 2).min())
    assert res.A == pytest.approx(max((mu + 2 * su).max(), (md + 2 * sd).max())
                                  - min((mu - 2 * su).min(), (md - 2 * sd).min()))
    # a hand value: target -10, FWD cycles (-10.0000990190 ... -10.0000940190)
    fwd = np.array([-10.0000990190, -10.0000940190, -10.0000820190, -10.0000910190,
                    -10.0000940190]) + 10
    t0 = res.targets[0]
    assert t0.mean_up == pytest.approx(fwd.mean(), abs=1e-13)
    assert t0.mean_up * 1000 == pytest.approx(-0.09202, abs=1e-5)  # um
    assert res.warnings == ()


deviation = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.integers(2, 6), st.data())
def test_iso230_2_invariants(n_targets, cycles, data):
    targets = np.arange(n_targets) * 10.0
    t, d, a = [], [], []
    for target in targets:
        for direction in ("up", "down"):
            for _ in range(cycles):
                t.append(target)
                d.append(direction)
                a.append(target + data.draw(deviation))
    res = iso230_2(t, d, a)
    eps = 1e-12
    assert res.M <= res.E + eps
    assert res.E + eps >= max(res.E_up, res.E_down)
    assert res.R + eps >= max(res.R_up, res.R_down)
    assert res.A + eps >= max(res.A_up, res.A_down)
    assert res.B + eps >= abs(res.B_mean)


def test_iso230_2_needs_both_directions():
    with pytest.raises(ValueError, match="both directions"):
        iso230_2([0, 0], ["up", "up"], [0.1, 0.2])
