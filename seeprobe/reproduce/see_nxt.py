"""Re-deriving the NXT study's Table 2, Figs. 16-18 and chi-squared values from the raw data.

Every published number gets up to three rows:

- ``<id>`` -- the correct computation (all runs of the .txt files, ``seeprobe.stats``);
- ``<id>.chebyshev`` -- the same after the two-stage Chebyshev exclusion of ``seeprobe.stats``;
- ``<id>.seed`` -- the seed's own method, replicated here by the ``seed_*`` functions (and only
  here): the spreadsheet's rows, sums divided by n - 1, numpy's ddof=0 variance, truncation to
  two decimals, the density-against-pdf "chi-squared" of the authors' script.

Coordinates are the files' pixels of the rectified sheet image, ``u`` right and ``v`` down (the
authors label the same integers mm); headings are counter-clockwise positive (Table 2's sign).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from seeprobe.conventions import unwrap_about_deg
from seeprobe.reproduce.nxt_sheet import EXPECTED_FILES, load_nxt_data
from seeprobe.reproduce.result import ReproductionResult, Row, Tolerance, compare, difference
from seeprobe.reproduce.spec import StudySpec, load_spec
from seeprobe.stats.circular import circular_mean_deg, circular_sample_std_deg
from seeprobe.stats.normality import chi2_normality, shapiro_wilk
from seeprobe.stats.outliers import chebyshev_mask, parse_outlier_policy
from seeprobe.stats.pca import pca

__all__ = ["ARCS", "PoseStats", "icc_end_pose", "pose_statistics", "reproduce_see_nxt",
           "seed_chi_squared", "seed_mean", "seed_pca_scores", "seed_remove_outliers",
           "seed_truncate", "seed_variance"]

#: Table 2 column -> (condition in the runs table, figure with its true/achieved table)
ARCS = {"forward": ("straight", "fig18"), "right": ("right", "fig16"), "left": ("left", "fig17")}
#: heading sign each figure prints, relative to counter-clockwise: Figs. 16-17 copy the sheet's
#: image-frame (v down) angle of the arcs, Table 2 and Fig. 18 the counter-clockwise one.
FIGURE_HEADING_SIGN = {"fig16": -1.0, "fig17": -1.0, "fig18": 1.0}


# --------------------------------------------------------------------------- correct statistics
@dataclass(frozen=True)
class PoseStats:
    """Mean and variance of one condition's end poses (px, px^2, deg, deg^2); n per variable."""

    n: dict[str, int]
    mean_x: float
    mean_y: float
    mean_theta: float
    var_x: float
    var_y: float
    var_theta: float


def pose_statistics(u: np.ndarray, v: np.ndarray, theta_deg: np.ndarray) -> PoseStats:
    """Sample means (sum/n) and variances (ddof=1); the heading's about its circular mean."""
    u, v, th = (np.asarray(a, dtype=float) for a in (u, v, theta_deg))
    u, v, th = u[np.isfinite(u)], v[np.isfinite(v)], th[np.isfinite(th)]
    return PoseStats({"x": u.size, "y": v.size, "theta": th.size},
                     float(np.mean(u)), float(np.mean(v)), circular_mean_deg(th),
                     float(np.var(u, ddof=1)), float(np.var(v, ddof=1)),
                     circular_sample_std_deg(th) ** 2)


def _excluded(values: np.ndarray, policy_text: str, *, angle: bool = False) -> np.ndarray:
    """Values with the outliers of ``policy_text`` set to NaN (headings judged unwrapped)."""
    policy = parse_outlier_policy(policy_text)
    x = np.asarray(values, dtype=float)
    judged = x
    if angle:  # judge deviations from the circular mean, not raw angles across the seam
        judged = unwrap_about_deg(x, circular_mean_deg(x))
    if policy.method == "none":
        return x
    if policy.method not in ("chebyshev", "chebyshev-unimodal"):
        raise ValueError(f"per-variable outlier policy expected, got {policy_text!r}")
    mask = chebyshev_mask(judged, policy.p1, policy.p2,
                          unimodal=policy.method == "chebyshev-unimodal")
    return np.where(mask, np.nan, x)


# ------------------------------------------------------------ the seed's own methods (replicas)
def seed_mean(x: np.ndarray) -> float:
    """The seed's Table 2 mean: the sum divided by n - 1.

    No formula is printed; this one rule reproduces all nine published means of Table 2 from
    the sheet's rows (published / true mean = 19/18 forward and left, 22/21 right, in x, y and
    the heading alike -- so it is not a mm/px scale, which would leave angles alone).
    """
    x = np.asarray(x, dtype=float)
    return float(np.sum(x) / (x.size - 1))


def seed_variance(x: np.ndarray) -> float:
    """The seed's Table 2 'Variance' (printed with a '±' and in mm): numpy's np.var, ddof=0."""
    return float(np.var(np.asarray(x, dtype=float)))


def seed_truncate(value: float, decimals: int = 2) -> float:
    """Cut (not round) to ``decimals``, as Table 2's 690.38 (690.389) and 104.03 (104.039)."""
    scale = 10.0**decimals
    return math.trunc(round(value * scale, 6)) / scale


def seed_remove_outliers(data: np.ndarray, pp1: float, pp2: float) -> np.ndarray:
    """Indices of ``data`` the seed's ``remove_outliers`` (section 2.3.1) keeps, replicated.

    Stage 1 trims at mu1 +- sigma1/sqrt(pp1) (numpy std, ddof=0) and what it trims stays
    trimmed; stage 2 computes its upper cut on the survivors but then indexes the survivors
    with positions found in the already cut array (the listing's last line), so the lower cut
    of stage 2 lands on the wrong points whenever the upper cut removed any.
    """
    x = np.asarray(data, dtype=float)
    k1, k2 = 1.0 / math.sqrt(pp1), 1.0 / math.sqrt(pp2)
    mu1, s1 = float(np.mean(x)), float(np.std(x))
    idx = np.where(x <= mu1 + k1 * s1)[0]
    idx = idx[np.where(x[idx] >= mu1 - k1 * s1)[0]]
    new = x[idx]
    mu2, s2 = float(np.mean(new)), float(np.std(new))
    upper_kept = new[np.where(new <= mu2 + k2 * s2)[0]]
    return idx[np.where(upper_kept >= mu2 - k2 * s2)[0]]


def seed_pca_scores(xy: np.ndarray) -> np.ndarray:
    """Scores on the principal axes as the published PCA chi-squared values need them.

    Column-centred, eigenvectors of the scatter matrix in descending order, each score column
    then sorted on its own (as in the authors' script). Their repository's script centres by
    the grand mean of x and y together instead, which does not give the published 0.165/0.460.
    """
    xy = np.asarray(xy, dtype=float)
    dev = xy - xy.mean(axis=0)
    _, vecs = np.linalg.eigh(dev.T @ dev)
    return np.sort(dev @ vecs[:, ::-1], axis=0)


def seed_chi_squared(values: np.ndarray, bins: int) -> float:
    """The number the seed prints as 'chi-squared' (its Chi-Square.py), replicated.

    The normal pdf (mu, sigma with ddof=0) is evaluated at 50 points over
    mu +- 3 sigma; each point is given the histogram DENSITY (``bins`` equal bins) of the bin
    it falls in (zero outside); the result is sum((density - pdf)^2 / pdf). Densities are not
    counts, so this is no chi-squared statistic and has no chi-squared distribution. (The
    authors' scipy accepted the mismatched totals; today's ``scipy.stats.chisquare`` refuses
    them, so the sum is written out.)
    """
    x = np.sort(np.asarray(values, dtype=float))
    mu, sigma = float(np.mean(x)), float(np.std(x))
    grid = np.linspace(mu - 3 * sigma, mu + 3 * sigma, 50)
    pdf = np.exp(-0.5 * ((grid - mu) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
    density, edges = np.histogram(x, bins=bins, density=True)
    # bin index of each grid point: 0 left of the data, len(density)+1 right of it
    levels = np.concatenate([[0.0], density, [0.0]])
    upper = np.concatenate([edges, [grid.max()]])
    index = np.searchsorted(upper, grid, side="left")
    observed = levels[np.minimum(index, levels.size - 1)]
    return float(np.sum((observed - pdf) ** 2 / pdf))


def _seed_heading_ccw(sheet: pd.DataFrame) -> np.ndarray:
    """Counter-clockwise heading from the sheet's marker columns (Table 2's sign)."""
    return np.degrees(np.arctan2(-(sheet["v_front_px"] - sheet["v_back_px"]),
                                 sheet["u_front_px"] - sheet["u_back_px"])).to_numpy()


# -------------------------------------------------------------------- section 2.4.1 (the ICC)
def icc_end_pose(
    start_u: float, start_v: float, start_heading_deg: float, *, speed_mm_s: float,
    turn_rate_pct: float, wheel_base_mm: float, time_s: float, turn: int,
) -> tuple[float, float, float, dict[str, float]]:
    """True end pose of section 2.4.1 in sheet pixels (v down), heading counter-clockwise.

    The outer wheel runs at ``speed``, the inner at speed (100 - TURN_RATE)/100; the robot
    turns about the instantaneous centre of curvature at R = l/2 (V_l + V_r)/(V_r - V_l) with
    omega = (V_r - V_l)/l for ``time_s``; ``turn`` is +1 left, -1 right, 0 straight
    (d = speed x time). Returns (u, v, heading_deg, intermediate values).
    """
    v_fast = speed_mm_s
    v_slow = speed_mm_s * (100.0 - turn_rate_pct) / 100.0
    radius = wheel_base_mm / 2.0 * (v_slow + v_fast) / (v_fast - v_slow)
    omega = (v_fast - v_slow) / wheel_base_mm
    phi = omega * time_s
    if turn == 0:
        fwd, left, dtheta = speed_mm_s * time_s, 0.0, 0.0
    else:
        fwd, left, dtheta = radius * math.sin(phi), turn * radius * (1 - math.cos(phi)), turn * phi
    h = math.radians(start_heading_deg)
    dx = fwd * math.cos(h) - left * math.sin(h)  # in the y-up frame
    dy = fwd * math.sin(h) + left * math.cos(h)
    info = {"v_slow_mm_s": v_slow, "radius_mm": radius, "omega_rad_s": omega,
            "turn_deg": math.degrees(phi), "straight_d_mm": speed_mm_s * time_s}
    return start_u + dx, start_v - dy, start_heading_deg + math.degrees(dtheta), info


# ----------------------------------------------------------------------------- the audit itself
class _Rows:
    """Collects rows against the spec (looks every published value up by id)."""

    def __init__(self, spec: StudySpec):
        self.spec = spec
        self.rows: list[Row] = []

    def compare(self, id: str, recomputed, *, suffix: str = "", note: str | None = None,
                why: str | None = None, tolerance: Tolerance | None = None) -> Row:
        pub = self.spec[id]
        label = {"": "", "chebyshev": " [Chebyshev-excluded]", "seed": " [seed's method]"}
        quantity = f"{pub.quantity} ({pub.source}){label.get(suffix, ' [' + suffix + ']')}"
        row = compare(f"{id}.{suffix}" if suffix else id, quantity, pub.value, recomputed,
                      tolerance or pub.tolerance, note=note, why_differs=why)
        self.rows.append(row)
        return row

    def add(self, row: Row) -> Row:
        self.rows.append(row)
        return row


def _per_condition(runs: pd.DataFrame, condition: str) -> tuple[np.ndarray, ...]:
    sel = runs[(runs["condition"] == condition) & (runs["status"] == "ok")].sort_values("trial")
    # load_nxt_runs flips y to point up; the published table keeps the image's v (down)
    return (sel["x_px"].to_numpy(float), -sel["y_px"].to_numpy(float),
            sel["theta_deg"].to_numpy(float), sel["trial"].to_numpy(int))


def _sheet_missing_trials(u: np.ndarray, v: np.ndarray, sheet: pd.DataFrame) -> list[int]:
    """Trials (1-based) of the .txt runs whose back-marker (u, v) the sheet does not hold."""
    pool = [tuple(r) for r in sheet[["u_back_px", "v_back_px"]].to_numpy()]
    missing = []
    for i, key in enumerate(zip(u, v, strict=True), start=1):
        if key in pool:
            pool.remove(key)
        else:
            missing.append(i)
    return missing


def reproduce_see_nxt(data_dir: str | Path, *, figures: bool = True) -> ReproductionResult:
    """Audit Table 2, Figs. 16-18 and the chi-squared values of section 2.4.

    Parameters
    ----------
    data_dir : folder with start/forward/left/right.txt and Results.xlsx.
    figures : build the matplotlib figures for the PDF.

    Raises
    ------
    seeprobe.reproduce.nxt_data.NxtDataError
        When the folder or one of its files is missing or malformed (the CLI: exit 2).
    """
    spec = load_spec("see-nxt")
    params = spec.raw.get("parameters") or {}
    policy = str(params.get("outliers", "chebyshev:0.1,0.01"))
    runs, sheet = load_nxt_data(data_dir)
    out = _Rows(spec)
    data = _condition_data(runs, sheet, policy)
    _run_count_rows(out, data)
    _table2_rows(out, data, policy)
    findings = [_forward_heading_rows(out, data, spec, policy), _scale_rows(out, data, spec),
                _variance_finding(data), _heading_sign_rows(out, data, spec)]
    start = _start_pose(runs, params)
    true_pose = _icc_rows(out, spec, start)
    _figure_rows(out, data, spec, true_pose, start)
    findings += [_chi_squared_rows(out, data, spec, params, policy),
                 _start_finding(start, sheet, data)]
    figs = tuple(_figures(data, true_pose, spec, start.u, start.v)) if figures else ()
    provenance = {"data": str(Path(data_dir).resolve()),
                  "outlier_policy": policy,
                  **{f"sha256 {name}": hashlib.sha256((Path(data_dir) / name).read_bytes())
                     .hexdigest()[:16] for name in EXPECTED_FILES}}
    return ReproductionResult("see-nxt", tuple(out.rows), tuple(findings), figs, spec.title,
                              provenance)


def _condition_data(runs: pd.DataFrame, sheet: dict, policy: str) -> dict[str, dict]:
    """Per Table 2 column: the runs (``x``, ``y``, ``theta``: u, v, heading), the sheet's rows
    (``seed``: the same variables as Table 2 reads them), and their statistics."""
    data: dict[str, dict] = {}
    for col, (condition, _fig) in ARCS.items():
        u, v, th, trials = _per_condition(runs, condition)
        sh = sheet[condition]
        data[col] = {"x": u, "y": v, "theta": th, "trials": trials, "sheet": sh,
                     "seed": {"x": sh["u_back_px"].to_numpy(), "y": sh["v_back_px"].to_numpy(),
                              "theta": _seed_heading_ccw(sh)},
                     "missing": _sheet_missing_trials(u, v, sh),
                     "correct": pose_statistics(u, v, th),
                     "chebyshev": pose_statistics(_excluded(u, policy), _excluded(v, policy),
                                                  _excluded(th, policy, angle=True))}
    return data


def _run_count_rows(out: _Rows, data: dict) -> None:
    """How many runs each trajectory holds, in the files and in the sheet."""
    for col in ARCS:
        d = data[col]
        n_txt, n_sheet = d["x"].size, len(d["sheet"])
        miss = d["missing"]
        out.compare(f"runs.{col}", n_txt,
                    note=f"{n_txt} runs in {'forward' if col == 'forward' else col}.txt,"
                         f" {n_sheet} in the sheet" + (f" (runs {miss} are not in the sheet)"
                                                       if miss else ""),
                    why="the data holds another number of runs than the protocol states")


def _table2_rows(out: _Rows, data: dict, policy: str) -> None:
    """Table 2: each mean and variance, correct, after exclusion, and the seed's way."""
    names = {"mean_x": "x", "mean_y": "y", "mean_theta": "theta",
             "var_x": "x", "var_y": "y", "var_theta": "theta"}
    for col in ARCS:
        d = data[col]
        seed_cols = d["seed"]
        n_sh = len(d["sheet"])
        for q, var in names.items():
            id = f"table2.{col}.{q}"
            correct = getattr(d["correct"], q)
            cheb = getattr(d["chebyshev"], q)
            seed = seed_truncate(seed_mean(seed_cols[var]) if q.startswith("mean")
                                 else seed_variance(seed_cols[var]))
            unit = "deg" if var == "theta" else "px"
            kind = "mean" if q.startswith("mean") else "variance"
            why = None
            if kind == "mean":
                why = (f"the seed's value is the sum of the sheet's {n_sh} rows divided by"
                       f" {n_sh - 1} ({seed:.2f}), not the mean of the {d['x'].size} runs")
            else:
                why = (f"the seed's value is numpy's ddof=0 variance of the sheet's {n_sh} rows"
                       f" ({seed:.2f} {unit}^2, printed as '± ... mm'), not the sample"
                       f" variance (ddof=1) of the {d['x'].size} runs; a variance is in"
                       f" {unit}^2, not {unit}, and not a '±' interval")
            out.compare(id, correct, why=why,
                        note=f"{kind} of {d['correct'].n[var]} runs")
            n_kept = d["chebyshev"].n[var]
            out.compare(id, cheb, suffix="chebyshev",
                        note=f"{policy} (seeprobe.stats): {d['x'].size - n_kept} of"
                             f" {d['x'].size} runs excluded",
                        why="outlier exclusion does not explain it either")
            out.compare(id, seed, suffix="seed",
                        note=(f"sum/(n-1) of the sheet's {n_sh} rows, truncated" if kind == "mean"
                              else f"np.var (ddof=0) of the sheet's {n_sh} rows, truncated"))


def _forward_heading_rows(out: _Rows, data: dict, spec: StudySpec, policy: str) -> str:
    """What explains the forward Mean_Theta 14.45 deg; returns the finding."""
    f = data["forward"]
    pub_theta = float(spec.value("table2.forward.mean_theta"))
    loo = [float(np.mean(np.delete(f["theta"], i))) for i in range(f["theta"].size)]
    k = int(np.argmin(np.abs(np.array(loo) - pub_theta)))
    flagged = np.where(np.isnan(_excluded(f["theta"], policy, angle=True)))[0] + 1
    pol = parse_outlier_policy(policy)
    seed_kept = seed_remove_outliers(f["theta"], pol.p1, pol.p2)
    seed_removed = sorted(set(range(1, f["theta"].size + 1)) - set((seed_kept + 1).tolist()))
    out.add(compare(
        "explain.forward_theta.leave_one_out",
        f"Mean_Theta forward with run {k + 1} left out (Table 2: 14.45 deg)",
        pub_theta, loo[k], spec["table2.forward.mean_theta"].tolerance,
        note=(f"run {k + 1} of forward.txt (heading {f['theta'][k]:.2f} deg) left out of the 21"
              f" gives {loo[k]:.4f}; all 21 give {np.mean(f['theta']):.4f}. The seed's own"
              f" remove_outliers ({pol.p1:g}, {pol.p2:g}) removes run(s) {seed_removed}: its stage"
              f" 1 trims at k = {1 / math.sqrt(pol.p1):.2f} and never gives the point back; the"
              f" two-stage rule done right (stage-2 limits, k = {1 / math.sqrt(pol.p2):.0f})"
              f" flags {flagged.tolist() or 'none'}. The sheet's 19 rows summed and"
              f" divided by 18 give {seed_mean(f['seed']['theta']):.4f}, which also"
              " prints as 14.45 and is the one rule that explains every Table 2 mean")))
    return (
        f"Forward Mean_Theta 14.45 deg: all 21 runs give {np.mean(f['theta']):.2f} deg; leaving"
        f" out run {k + 1} (heading {f['theta'][k]:.2f} deg, the run the seed's own outlier code"
        f" removes in its stage 1, which the stage-2 rule done right keeps) gives {loo[k]:.3f}."
        " The same 14.45 also follows from the sheet's 19 rows divided by"
        " 18 -- the rule behind all nine Table 2 means.")


def _scale_rows(out: _Rows, data: dict, spec: StudySpec) -> str:
    """The 'mm per px' each published mean implies; returns the finding."""
    scales_txt = []
    for col, (_condition, _fig) in ARCS.items():
        d = data[col]
        n_sh = len(d["sheet"])
        for var, sheet_values in d["seed"].items():
            q, txt_values = f"mean_{var}", d[var]
            pub = float(spec.value(f"table2.{col}.{q}"))
            implied = pub / float(np.mean(sheet_values))
            implied_txt = pub / float(np.mean(txt_values))
            scales_txt.append(implied_txt)
            out.add(compare(
                f"explain.scale.{col}.{var}",
                f"'mm per px' implied by Table 2 {q} ({col}): published / mean of the sheet's"
                f" {n_sh} rows, against n/(n-1)",
                round(implied, 6), n_sh / (n_sh - 1),
                Tolerance(abs=spec[f"table2.{col}.{q}"].tolerance.abs / abs(np.mean(sheet_values))),
                note=(f"published / mean of all {txt_values.size} .txt runs = {implied_txt:.4f};"
                      f" the data carries no sheet scale, and the ratio equals"
                      f" {n_sh}/{n_sh - 1} = {n_sh / (n_sh - 1):.5f}"
                      + (" in a heading too, which no length scale changes" if var == "theta"
                         else ""))))
    return (
        "The published 'mm' means are not pixel means times a sheet scale: against all .txt runs"
        f" published/pixel-mean spans {min(scales_txt):.4f}-{max(scales_txt):.4f} (the"
        " 'about 1.05'), but against the sheet's rows it is n/(n-1) exactly (19/18 = 1.05556"
        " forward and left, 22/21 = 1.04762 right) in x, y and the heading: sums divided by"
        " n - 1. The files carry no scale; the authors' 'mm' are pixels of the rectified image.")


def _variance_finding(data: dict) -> str:
    """What the printed Variance_Y values are."""
    vy = {c: data[c]["correct"].var_y for c in ARCS}
    return (
        "Variance_Y '± 104.03 / 104.06 / 104.61' (forward/right/left) against sample variances"
        f" of the runs {vy['forward']:.1f} / {vy['right']:.1f} / {vy['left']:.1f} px^2: the"
        " printed values are numpy's ddof=0 variance of the sheet's rows (19, 22, 19), truncated"
        " -- forward and left without their first two runs -- so the near-equality is a"
        " coincidence of dropped runs and ddof; they are variances in px^2, not '±' mm.")


def _heading_sign_rows(out: _Rows, data: dict, spec: StudySpec) -> str:
    """The sign of the arc headings: Figs. 16-17 against Table 2; returns the finding."""
    for col, fig in (("right", "fig16"), ("left", "fig17")):
        fig_value = float(spec.value(f"{fig}.achieved_theta"))
        t2 = float(spec.value(f"table2.{col}.mean_theta"))
        ccw = data[col]["correct"].mean_theta
        out.add(Row(
            f"sign.{fig}.achieved_theta",
            f"achieved mean heading, {col} arc: {spec[fig + '.achieved_theta'].source} against"
            " Table 2 Mean_Theta (the same mean)",
            fig_value, t2, difference(fig_value, t2), "inconsistent",
            note=(f"Table 2 prints {t2:+.2f}, the figure {fig_value:+.3f}: opposite signs for one"
                  f" mean. The data's counter-clockwise heading is {ccw:+.2f} deg (the {col} arc"
                  f" turns {'clockwise' if ccw < 0 else 'counter-clockwise'}); the figures copy"
                  " the sheet's image-frame angle (v down), Table 2 and Fig. 18 the"
                  " counter-clockwise one")))
    return (
        "Table 2 gives the right arc -24.81 deg and the left +40.88 deg; Figs. 16-17 give"
        " +24.814 and -40.88 for the same means (and true headings +29 / -38). The figures copy"
        " the spreadsheet's image-frame angles (v down) for the arcs while its forward sheet and"
        " Fig. 18 use the counter-clockwise sign: one table, two conventions.")


@dataclass(frozen=True)
class _Start:
    """The mean start pose of start.txt (px), and the heading the arcs are taken along."""

    u: float
    v: float
    heading_deg: float
    headings_deg: np.ndarray

    @property
    def note(self) -> str:
        return (f"from the mean start pose of the {self.headings_deg.size} start rows (u"
                f" {self.u:.1f}, v {self.v:.1f} px; mean start heading"
                f" {np.mean(self.headings_deg):.2f} deg, the arc taken along the template's"
                f" axis, {self.heading_deg:g} deg), 1 px = 1 mm")


def _start_pose(runs: pd.DataFrame, params: dict) -> _Start:
    su, sv, sth, _ = _per_condition(runs, "start")
    return _Start(float(np.mean(su)), float(np.mean(sv)),
                  float(params.get("start_heading_deg", 0.0)), sth)


def _icc_rows(out: _Rows, spec: StudySpec, start: _Start) -> dict[str, tuple]:
    """Section 2.4.1: the ICC computation of the true end poses; returns them per column."""
    p = {k.split(".", 1)[1]: float(spec.value(k)) for k in spec.ids("icc.")}
    true_pose = {}
    info = {}
    for col, turn in (("forward", 0), ("right", -1), ("left", 1)):
        true_pose[col] = icc_end_pose(start.u, start.v, start.heading_deg,
                                      speed_mm_s=p["speed_mm_s"], turn_rate_pct=p["turn_rate_pct"],
                                      wheel_base_mm=p["wheel_base_mm"], time_s=p["sleep_s"],
                                      turn=turn)
        info = true_pose[col][3]
    out.compare("icc.straight_d_mm", info["straight_d_mm"])
    printed_vl = p["speed_mm_s"] / 100.0 * (p["speed_mm_s"] - p["turn_rate_pct"])
    out.add(Row("icc.v_l_mm_s.as_printed", "V_l evaluated as printed, 180/100 x (180 - 10)"
                " (section 2.4.1)", spec.value("icc.v_l_mm_s"), printed_vl,
                difference(spec.value("icc.v_l_mm_s"), printed_vl), "inconsistent",
                note=f"180/100 x (180 - 10) = {printed_vl:g}, not 162; 180/100 x (100 - 10) = 162"
                     " is meant"))
    out.compare("icc.v_l_mm_s", info["v_slow_mm_s"], note="V_r x (100 - TURN_RATE)/100")
    out.compare("icc.radius_mm", info["radius_mm"])
    out.compare("icc.omega_rad_s", info["omega_rad_s"])
    out.compare("icc.turn_deg", info["turn_deg"])
    return true_pose


def _figure_rows(out: _Rows, data: dict, spec: StudySpec, true_pose: dict,
                 start: _Start) -> None:
    """Figs. 16-18: true, achieved and their difference, each against the figure."""
    start_note = start.note
    for col, (_condition, fig) in ARCS.items():
        d = data[col]
        tu, tv, tth, _ = true_pose[col]
        sign = FIGURE_HEADING_SIGN[fig]
        signed = " (in the figure's sign)" if sign < 0 else ""
        true_vals = {"x": tu, "y": tv, "theta": sign * tth}
        for var, value in true_vals.items():
            out.compare(f"{fig}.true_{var}", value, note=start_note + signed,
                        why="section 2.4.1's ICC computation does not give the published true"
                            " pose, which the authors drew by hand on the sheet (steps 1-4)")
        c = d["correct"]
        achieved = {"x": c.mean_x, "y": c.mean_y, "theta": sign * c.mean_theta}
        seed_cols = ({**d["seed"], "theta": d["sheet"]["theta_sheet_deg"].to_numpy()}
                     if sign < 0 else d["seed"])
        seed_ach = {var: seed_mean(x) for var, x in seed_cols.items()}
        for var in ("x", "y", "theta"):
            out.compare(f"{fig}.achieved_{var}", achieved[var],
                        note=f"mean of all {d['x'].size} runs{signed}",
                        why="the figure repeats Table 2's sum/(n-1) of the sheet's rows")
            digits = 3 if (fig == "fig16" and var == "theta") else 2
            out.compare(f"{fig}.achieved_{var}", seed_truncate(seed_ach[var], digits),
                        suffix="seed", note="sum/(n-1) of the sheet's rows"
                        + (", the sheet's own heading column" if sign < 0 and var == "theta"
                           else ""))
        for var in ("x", "y", "theta"):
            pub_true = float(spec.value(f"{fig}.true_{var}"))
            pub_ach = float(spec.value(f"{fig}.achieved_{var}"))
            pub_diff = float(spec.value(f"{fig}.difference_{var}"))
            internal = pub_ach - pub_true
            tol = spec[f"{fig}.difference_{var}"].tolerance
            rid = f"{fig}.difference_{var}.internal"
            quantity = (f"{spec[f'{fig}.difference_{var}'].quantity}: the figure's own achieved"
                        f" - true ({spec[f'{fig}.difference_{var}'].source})")
            verdict, note = "inconsistent", None
            if tol.holds(pub_diff, internal):
                verdict = "reproduced"
            elif tol.holds(pub_diff, -internal):
                note = (f"printed as true - achieved ({pub_true:g} - {pub_ach:g} ="
                        f" {-internal:.3f}) while the other rows print achieved - true (or its"
                        " magnitude): mixed signs")
            elif tol.holds(pub_diff, abs(internal)):
                note = (f"printed as a magnitude; achieved - true = {internal:.2f} (the sign,"
                        " which says where the robot stopped, is dropped)")
            else:
                note = (f"arithmetic: |{pub_ach:g} - {pub_true:g}| = {abs(internal):.2f}, not"
                        f" {pub_diff:g}")
            out.add(Row(rid, quantity, pub_diff, internal, internal - pub_diff, verdict, note))
            correct_diff = achieved[var] - true_vals[var]
            out.compare(f"{fig}.difference_{var}", correct_diff,
                        note="achieved mean of all runs - ICC true pose" + signed,
                        why="both of its terms differ (see the true and achieved rows)")


def _chi_squared_rows(out: _Rows, data: dict, spec: StudySpec, params: dict,
                      policy: str) -> str:
    """The chi-squared values of section 2.4; returns the finding."""
    bins = params.get("chi2_bins")
    chi_inputs = {
        "chi2.straight.x": ("forward", "x", 5), "chi2.straight.y": ("forward", "y", 5),
        "chi2.straight.theta": ("forward", "theta", 5),
        "chi2.right.pca1": ("right", "pca1", 4), "chi2.right.pca2": ("right", "pca2", 4)}
    for id, (col, var, seed_bins) in chi_inputs.items():
        d = data[col]
        sh = d["sheet"]
        if var.startswith("pca"):
            j = int(var[-1]) - 1
            res = pca(np.column_stack([d["x"], d["y"]]), ("x_px", "y_px"))
            centred = np.column_stack([d["x"], d["y"]]) - np.array(res.mean)
            x_all = centred @ np.array(res.components[j])
            xy_ex = np.column_stack([_excluded(d["x"], policy), _excluded(d["y"], policy)])
            xy_ex = xy_ex[np.all(np.isfinite(xy_ex), axis=1)]
            res_ex = pca(xy_ex, ("x_px", "y_px"))
            x_ex = (xy_ex - np.array(res_ex.mean)) @ np.array(res_ex.components[j])
            seed_x = seed_pca_scores(sh[["u_back_px", "v_back_px"]].to_numpy())[:, j]
        else:
            x_all = d[var]
            x_ex = _excluded(x_all, policy, angle=var == "theta")
            seed_x = sh["theta_sheet_deg"].to_numpy() if var == "theta" else d["seed"][var]
        for suffix, values in (("", x_all), ("chebyshev", x_ex)):
            t = chi2_normality(values, bins=bins)
            n = int(np.isfinite(values).sum())
            if t.statistic is None:
                out.add(Row(f"{id}.{suffix}" if suffix else id,
                            f"{spec[id].quantity} ({spec[id].source})", spec.value(id), None,
                            None, "not recomputable", note=t.note or "test not done"))
                continue
            verdict_note = ("normality not rejected at 0.05" if t.pvalue > 0.05
                            else "normality rejected at 0.05")
            sw = shapiro_wilk(values)
            if sw.pvalue is not None:
                verdict_note += f" (Shapiro-Wilk p = {sw.pvalue:.3f})"
            out.compare(id, round(float(t.statistic), 4), suffix=suffix,
                        note=(f"Pearson X^2 on counts, n = {n}, {t.extra.get('bins')} bins,"
                              f" dof = {t.dof}, p = {t.pvalue:.3f}: {verdict_note}"),
                        why="the seed's number is not a chi-squared statistic (histogram"
                            " densities against the normal pdf at 50 grid points) and cannot be"
                            " compared with a chi-squared distribution; no p-value, no dof was"
                            " given")
        pol = parse_outlier_policy(policy)
        kept = seed_remove_outliers(seed_x, pol.p1, pol.p2)
        after = (f"; after the seed's own remove_outliers ({seed_x.size - kept.size} of"
                 f" {seed_x.size} dropped) it would be"
                 f" {seed_chi_squared(np.sort(seed_x[kept]), seed_bins):.3f}"
                 if kept.size < seed_x.size else
                 "; the seed's own remove_outliers drops nothing here")
        out.compare(id, round(seed_chi_squared(seed_x, seed_bins), 4), suffix="seed",
                    note=f"the authors' script on the sheet's {len(sh)} rows, {seed_bins} bins,"
                         " no outlier removal (section 2.2 step 1 is not applied)" + after)
    return (
        "The section 2.4 'chi-squared' values are reproduced exactly by the authors' script"
        " (seed_chi_squared), which compares histogram densities with the normal pdf at 50 grid"
        " points: not a chi-squared statistic, so 'the data fit a Gaussian' (section 2.5) does"
        " not follow. Pearson's test on counts is given beside each (with so few runs it has"
        " one or two degrees of freedom and little power; Shapiro-Wilk is the better test).")


def _start_finding(start: _Start, sheet: dict, data: dict) -> str:
    """What the start poses say about the forward heading and the true poses."""
    sth, start_v = start.headings_deg, start.v
    return (
        f"Start poses: {sth.size} rows in start.txt ({len(sheet['start'])} in the sheet), not"
        f" paired with the runs; mean heading {np.mean(sth):.2f} deg (sample std"
        f" {np.std(sth, ddof=1):.2f}), so the robot left the template turned about"
        f" {np.mean(sth):.1f} deg to the left, which is part of the forward runs' mean heading"
        f" of {data['forward']['correct'].mean_theta:.2f} deg. Section 2.4.1's true poses"
        " start along the template's axis; the published ones (e.g. straight y = 302 against a"
        f" start at v = {start_v:.0f}) cannot come from its own ICC computation.")


def _figures(data: dict, true_pose: dict, spec: StudySpec, start_u: float, start_v: float):
    """End poses with the published and recomputed means and true poses; forward headings."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    colours = {"forward": "tab:blue", "right": "tab:red", "left": "tab:green"}
    for col, (_c, figname) in ARCS.items():
        d = data[col]
        ax.plot(d["x"], d["y"], ".", color=colours[col], ms=5, label=f"{col}: runs")
        if d["missing"]:
            m = np.array(d["missing"]) - 1
            ax.plot(d["x"][m], d["y"][m], "o", mfc="none", mec="k", ms=8,
                    label="runs not in the sheet" if col == "forward" else None)
        c = d["correct"]
        ax.plot(c.mean_x, c.mean_y, "+", color=colours[col], ms=14, mew=2)
        ax.plot(float(spec.value(f"table2.{col}.mean_x")),
                float(spec.value(f"table2.{col}.mean_y")), "x", color=colours[col], ms=10, mew=2)
        ax.plot(true_pose[col][0], true_pose[col][1], "s", mfc="none", mec=colours[col], ms=9)
        ax.plot(float(spec.value(f"{figname}.true_x")), float(spec.value(f"{figname}.true_y")),
                "D", color=colours[col], ms=6)
    ax.plot(start_u, start_v, "k^", ms=8, label="mean start")
    ax.plot([], [], "k+", ms=12, mew=2, label="mean of all runs")
    ax.plot([], [], "kx", ms=9, mew=2, label="Table 2 mean (published)")
    ax.plot([], [], "ks", mfc="none", ms=8, label="true pose, ICC (section 2.4.1)")
    ax.plot([], [], "kD", ms=6, label="true pose, published")
    ax.invert_yaxis()
    ax.set_aspect("equal")
    ax.set_xlabel("u (px, rectified sheet image)")
    ax.set_ylabel("v (px, down)")
    ax.set_title("NXT end poses: data, published and recomputed means and true poses")
    ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))
    ax.grid(alpha=0.3)
    fig.tight_layout()

    fig2 = Figure(figsize=(7.0, 3.2))
    ax = fig2.add_subplot(1, 1, 1)
    f = data["forward"]
    trials = np.arange(1, f["theta"].size + 1)
    ax.plot(trials, f["theta"], "o-", color="tab:blue", ms=4, label="forward runs")
    for m in f["missing"]:
        ax.plot(m, f["theta"][m - 1], "o", mfc="none", mec="k", ms=9)
    ax.axhline(np.mean(f["theta"]), color="tab:blue", ls="--",
               label=f"mean of all 21: {np.mean(f['theta']):.2f} deg")
    ax.axhline(float(spec.value("table2.forward.mean_theta")), color="tab:red", ls=":",
               label="Table 2: 14.45 deg")
    ax.set_xlabel("run (forward.txt line)")
    ax.set_ylabel("heading (deg, ccw)")
    ax.set_xticks(trials)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title("Forward headings: one run at 2 deg; circled runs are missing from the sheet")
    fig2.tight_layout()
    return [(fig, "NXT end poses in the rectified sheet image: every run of the .txt files,"
                  " the mean of all runs (+), Table 2's published mean (x), the true pose from"
                  " section 2.4.1's ICC computation (square) and the published true pose"
                  " (diamond); circled runs are missing from the authors' sheet"),
            (fig2, "Forward headings per run: run 13 (2.0 deg) is the run whose omission gives"
                   " 14.45 deg; the mean of all 21 runs is 13.86 deg")]
