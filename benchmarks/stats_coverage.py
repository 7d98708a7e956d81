"""Coverage and error-rate check of the analysis against the seed report's methods.

Side by side, in one seeded Monte-Carlo run:

1. 2-D pose scatter of n = 20: how often the NEXT pose falls inside
   - the seed-style n_std = 2 ellipse (baseline),
   - the chi2(0.95) ellipse with the estimated covariance,
   - seeprobe's F-based 95 % prediction ellipse;
   and how often seeprobe's 95 % confidence ellipse holds the TRUE mean.
2. Two groups with unequal spread and size (n = 10 vs n = 30, sd 1 and 3 both ways), equal means:
   type-I error at alpha = 0.05 of Student's t (scipy's default, used by the seed) vs Welch.

Run: ``python benchmarks/stats_coverage.py`` (about a minute); writes
``benchmarks/results/stats_coverage.json``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from scipy import stats

from seeprobe.stats.pca import scatter_ellipse
from seeprobe.stats.tests import welch_test

TRIALS = 20000


def ellipse_coverage(rng: np.random.Generator) -> dict:
    cov = np.array([[4.0, 1.5], [1.5, 1.0]])
    hits = {"n_std_2 (seed)": 0, "chi2 estimated cov": 0, "F prediction (seeprobe)": 0,
            "F confidence of the mean (seeprobe)": 0}
    for _ in range(TRIALS):
        X = rng.multivariate_normal([0, 0], cov, 21)
        S = np.cov(X[:20], rowvar=False)
        d = X[20] - X[:20].mean(0)
        q = d @ np.linalg.solve(S, d)
        hits["n_std_2 (seed)"] += q <= 4.0
        hits["chi2 estimated cov"] += q <= stats.chi2.ppf(0.95, 2)
        hits["F prediction (seeprobe)"] += scatter_ellipse(X[:20], 0.95, "prediction").contains(
            X[20])[0]
        hits["F confidence of the mean (seeprobe)"] += scatter_ellipse(
            X[:20], 0.95, "confidence").contains([0.0, 0.0])[0]
    return {k: round(v / TRIALS, 4) for k, v in hits.items()}


def type_one_error(rng: np.random.Generator, sd_small_group: float, sd_large_group: float) -> dict:
    student = welch = 0
    for _ in range(TRIALS):
        a, b = rng.normal(0, sd_small_group, 10), rng.normal(0, sd_large_group, 30)
        student += stats.ttest_ind(a, b).pvalue <= 0.05
        welch += welch_test(a, b).pvalue <= 0.05
    return {"student (seed, equal_var=True)": round(student / TRIALS, 4),
            "welch (seeprobe)": round(welch / TRIALS, 4), "nominal": 0.05}


def main() -> None:
    rng = np.random.default_rng(20191)
    t0 = time.perf_counter()
    result = {"trials": TRIALS, "target": 0.95,
              "next_pose_inside_ellipse_n20": ellipse_coverage(rng),
              "type_I_error_n10_sd1_vs_n30_sd3": type_one_error(rng, 1.0, 3.0),
              "type_I_error_n10_sd3_vs_n30_sd1": type_one_error(rng, 3.0, 1.0),
              "seconds": None}
    result["seconds"] = round(time.perf_counter() - t0, 1)
    out = Path(__file__).parent / "results" / "stats_coverage.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
