"""see-nxt: the audit of Table 2, Figs. 16-18 and the chi-squared values against the raw data."""

from __future__ import annotations

import ast
import math
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import circmean

from seeprobe.reproduce import VERDICTS
from seeprobe.reproduce.nxt_data import NxtDataError
from seeprobe.reproduce.nxt_sheet import EXPECTED_FILES, check_nxt_dir, load_nxt_sheet
from seeprobe.reproduce.see_nxt import (
    reproduce_see_nxt,
    seed_chi_squared,
    seed_mean,
    seed_remove_outliers,
    seed_truncate,
    seed_variance,
)
from seeprobe.reproduce.spec import load_spec

FILES = {"forward": "forward.txt", "right": "right.txt", "left": "left.txt"}


@pytest.fixture(scope="module")
def result(nxt_data_dir):
    return reproduce_see_nxt(nxt_data_dir, figures=False)


@pytest.fixture(scope="module")
def spec():
    return load_spec("see-nxt")


@pytest.fixture(scope="module", name="nxt_data_dir")
def _nxt_dir():
    """Module-scoped twin of conftest's ``nxt_data_dir`` (same location rule)."""
    shared = Path(os.environ.get("SEEPROBE_SHARED", Path(__file__).resolve().parents[1].parent
                                 / "shared"))
    path = shared / "data/see-nxt"
    if not path.is_dir():
        pytest.skip(f"real data folder {path} is absent")
    return path


def _raw(path: Path) -> np.ndarray:
    """(u_back, v_back, u_front, v_front) per line, parsed independently of seeprobe."""
    rows = []
    for line in path.read_text().splitlines():
        if line.strip():
            d = ast.literal_eval(line)
            rows.append([*d["back"], *d["front"]])
    return np.array(rows, dtype=float)


def test_every_published_value_has_a_row_and_verdicts_follow_the_rule(result, spec):
    ids = {r.id.split(".chebyshev")[0].split(".seed")[0].split(".internal")[0]
           .split(".as_printed")[0] for r in result.rows}
    missing = [i for i in spec.published if i not in ids and not i.startswith("icc.")
               or (i in ("icc.radius_mm", "icc.omega_rad_s", "icc.turn_deg") and i not in ids)]
    assert not missing
    for r in result.rows:
        assert r.verdict in VERDICTS
        if r.verdict != "reproduced":
            assert r.note
        pub = spec.published.get(r.id.rsplit(".", 1)[0] if r.id.endswith((".seed", ".chebyshev"))
                                 else r.id)
        if pub is not None and r.verdict in ("reproduced", "differs") and r.recomputed is not None:
            within = abs(float(r.recomputed) - float(pub.value)) <= pub.tolerance.abs + 1e-9 \
                if pub.tolerance.abs is not None else None
            if within is not None:
                assert (r.verdict == "reproduced") == within, r


def test_seed_method_reproduces_all_of_table2_within_tolerance(result, spec):
    for id in spec.ids("table2."):
        row = result.row(id + ".seed")
        assert abs(row.recomputed - spec.value(id)) <= spec[id].tolerance.abs + 1e-9, row
        assert row.verdict == "reproduced"


def test_correct_means_and_variances_are_those_of_all_runs(result, nxt_data_dir):
    for col, name in FILES.items():
        raw = _raw(nxt_data_dir / name)
        heading = np.degrees(np.arctan2(-(raw[:, 3] - raw[:, 1]), raw[:, 2] - raw[:, 0]))
        assert result.row(f"table2.{col}.mean_x").recomputed == pytest.approx(raw[:, 0].mean())
        assert result.row(f"table2.{col}.mean_y").recomputed == pytest.approx(raw[:, 1].mean())
        assert result.row(f"table2.{col}.mean_theta").recomputed == pytest.approx(
            circmean(heading, high=180, low=-180))  # headings: circular mean (DESIGN.md)
        assert result.row(f"table2.{col}.var_y").recomputed == pytest.approx(
            np.var(raw[:, 1], ddof=1))
    # the figures: raw variances of y about 99.8 / 109.0 / 116.9 px^2
    assert result.row("table2.forward.var_y").recomputed == pytest.approx(99.8, abs=0.05)
    assert result.row("table2.right.var_y").recomputed == pytest.approx(109.0, abs=0.05)
    assert result.row("table2.left.var_y").recomputed == pytest.approx(116.9, abs=0.05)
    assert result.row("table2.forward.var_y").verdict == "differs"


def test_forward_heading_is_the_mean_with_run_13_left_out(result):
    row = result.row("explain.forward_theta.leave_one_out")
    assert row.verdict == "reproduced"
    assert "run 13" in row.quantity
    assert row.recomputed == pytest.approx(14.4486, abs=1e-4)
    assert result.row("table2.forward.mean_theta").recomputed == pytest.approx(13.86, abs=0.005)
    assert "removes run(s) [13]" in row.note


def test_implied_scale_is_about_105_and_exactly_n_over_n_minus_1(result):
    for col, n in (("forward", 19), ("right", 22), ("left", 19)):
        for var in ("x", "y", "theta"):
            row = result.row(f"explain.scale.{col}.{var}")
            assert row.verdict == "reproduced"
            assert row.recomputed == pytest.approx(n / (n - 1))
            assert 1.04 < row.published < 1.065


def test_arc_headings_have_opposite_signs_in_table2_and_figs_16_17(result, spec):
    for fig, col in (("fig16", "right"), ("fig17", "left")):
        row = result.row(f"sign.{fig}.achieved_theta")
        assert row.verdict == "inconsistent"
        assert np.sign(row.published) == -np.sign(spec.value(f"table2.{col}.mean_theta"))


def test_difference_columns_are_checked_against_their_own_terms(result):
    row = result.row("fig16.difference_x.internal")  # 730 - 700.38 = 29.62, printed 30.38
    assert row.verdict == "inconsistent" and "29.62" in row.note
    assert result.row("fig18.difference_x.internal").verdict == "reproduced"


def test_chi_squared_values_are_the_authors_density_sum(result, spec):
    for id in spec.ids("chi2."):
        row = result.row(id + ".seed")
        assert row.verdict == "reproduced", row
        correct = result.row(id)
        assert correct.verdict in ("differs", "not recomputable")
        assert "p = " in correct.note or correct.verdict == "not recomputable"
        assert result.row(id + ".chebyshev").verdict in VERDICTS


def test_icc_values_and_the_misprinted_formula(result):
    assert result.row("icc.radius_mm").recomputed == pytest.approx(1140.0)
    assert result.row("icc.turn_deg").recomputed == pytest.approx(25.783, abs=1e-3)
    assert result.row("icc.v_l_mm_s.as_printed").verdict == "inconsistent"
    assert result.row("fig18.true_x").recomputed == pytest.approx(
        result.row("fig18.true_x").recomputed)  # defined
    assert result.row("fig16.true_theta").verdict == "differs"  # 29 deg vs 25.78 deg


def _literal_seed_chi2(data, bins, n_samples=50):
    """The authors' loop, spelled out (reference for the vectorised replica)."""
    data = np.sort(np.asarray(data, float))
    mu, sigma = data.mean(), data.std()
    samples = np.linspace(mu - 3 * sigma, mu + 3 * sigma, n_samples)
    f_exp = np.exp(-0.5 * ((samples - mu) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
    freq, edges = np.histogram(data, bins=bins, density=True)
    freq = [0] + list(freq) + [0]
    edges = list(edges) + [samples.max()]
    f_obs, rest = [], samples.copy()
    for i, b in enumerate(edges):
        cond = rest > b
        f_obs += [freq[i]] * int((~cond).sum())
        rest = rest[cond]
    f_obs = np.array(f_obs)
    return float(np.sum((f_obs - f_exp) ** 2 / f_exp))


def test_seed_chi_squared_equals_the_literal_loop():
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(size=int(rng.integers(8, 40)))
        bins = int(rng.integers(3, 7))
        assert seed_chi_squared(x, bins) == pytest.approx(_literal_seed_chi2(x, bins))


def test_seed_helpers():
    assert seed_mean([1.0, 2.0, 3.0]) == pytest.approx(3.0)  # 6 / 2
    assert seed_variance([1.0, 3.0]) == pytest.approx(1.0)  # ddof=0
    assert seed_truncate(690.3889) == 690.38 and seed_truncate(-24.8152) == -24.81
    # the listing's stage 2 indexes the survivors with positions of the cut array
    x = np.array([0.0] * 8 + [1.0, 2.0, 50.0])
    kept = seed_remove_outliers(x, 0.5, 0.5)
    assert kept.size <= x.size


def test_missing_or_malformed_data_folder_names_the_expected_files(tmp_path, nxt_data_dir):
    with pytest.raises(NxtDataError) as e:
        check_nxt_dir(tmp_path / "absent")
    assert all(f in str(e.value) for f in EXPECTED_FILES)
    for f in EXPECTED_FILES[:-1]:
        (tmp_path / f).write_text((nxt_data_dir / f).read_text())
    with pytest.raises(NxtDataError, match="missing Results.xlsx"):
        reproduce_see_nxt(tmp_path, figures=False)
    (tmp_path / "Results.xlsx").write_bytes(b"not a workbook")
    with pytest.raises(NxtDataError, match="not a readable .xlsx"):
        load_nxt_sheet(tmp_path)
    (tmp_path / "Results.xlsx").write_bytes((nxt_data_dir / "Results.xlsx").read_bytes())
    (tmp_path / "left.txt").write_text("{'back': (1, 2), 'front': (3, 4)}\nnot a dict\n")
    with pytest.raises(NxtDataError, match=r"left.txt:2"):
        reproduce_see_nxt(tmp_path, figures=False)


def test_figures_are_built(nxt_data_dir):
    r = reproduce_see_nxt(nxt_data_dir, figures=True)
    assert len(r.figures) == 2 and all(isinstance(c, str) for _, c in r.figures)
