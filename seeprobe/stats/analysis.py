"""The whole analysis of one measurement table -> one frozen :class:`AnalysisResult`.

Order of work, per group (condition, or condition/sample when a condition's trials hold
several samples): failed samples out (counted, warned) -> outliers flagged by the policy (a
sample flagged on any variable leaves all of them) -> mean (circular for ``_deg``), std
(ddof=1) -> normality -> the requested metrics. Then Welch tests for every pair of groups
that share a sample name, every variable, on the samples left after outliers, with Holm's
correction over the whole family of this analysis. An ISO 230-2 data set gets the ISO 230-2
figures instead.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from seeprobe.conventions import is_angle as _is_angle
from seeprobe.conventions import jsonable, unwrap_about_deg, wrap_deg
from seeprobe.conventions.analysis import ALL_METRICS, DEFAULT_POLICY
from seeprobe.conventions.errors import InputError
from seeprobe.stats.circular import circular_mean_deg, circular_sample_std_deg
from seeprobe.stats.iso230_2 import iso230_2_table
from seeprobe.stats.metrics import (
    SEED_LABEL,
    gum_uncertainty,
    iso5725,
    iso9283,
    seed_accuracy,
    seed_precision,
)
from seeprobe.stats.normality import normality
from seeprobe.stats.outliers import (
    OutlierPolicy,
    PolicyError,
    chebyshev_limits,
    chebyshev_mask,
    mahalanobis_mask,
    parse_outlier_policy,
)
from seeprobe.stats.pca import pca, scatter_ellipse
from seeprobe.stats.table import TableError, unit_of, validate_table
from seeprobe.stats.tests import holm, hotelling_one_sample, welch_test

__all__ = ["ALL_METRICS", "AnalysisError", "AnalysisResult", "Comparison", "GroupResult",
           "analyze_table", "group_name"]

#: Position and orientation columns each protocol kind records (declared, never guessed from
#: column names: an encoder ``x_mm`` and a camera ``t_x_mm`` are different measurands).
#: ``None`` is a bare table: the first set whose columns are all present is used.
POSE_COLUMNS: dict[str | None, tuple[tuple[tuple[str, ...], tuple[str, ...]], ...]] = {
    "diffdrive-runs": ((("x_mm", "y_mm"), ("theta_deg",)),),
    "arm-pick-place": ((("x_mm", "y_mm"), ("theta_deg",)),),
    "five-axis-calibration": ((("t_x_mm", "t_y_mm", "t_z_mm"), ("rx_deg", "ry_deg", "rz_deg")),),
    "five-axis-repeats": ((("t_x_mm", "t_y_mm", "t_z_mm"), ("rx_deg", "ry_deg", "rz_deg")),),
    None: (
        (("x_mm", "y_mm", "z_mm"), ("rx_deg", "ry_deg", "rz_deg")),
        (("x_mm", "y_mm", "z_mm"), ("theta_deg",)),
        (("x_mm", "y_mm"), ("theta_deg",)),
        (("t_x_mm", "t_y_mm", "t_z_mm"), ("rx_deg", "ry_deg", "rz_deg")),
        (("x_um", "y_um", "z_um"), ()),
        (("x_um", "y_um"), ()),
        (("x_px", "y_px"), ("theta_deg",)),
        (("x_mm",), ()),
        (("x_um",), ()),
    ),
}
PAIRS = ("all", "same-nominal")
LABELS = {
    "seed_accuracy": f"|desired - mean| / |desired|, {SEED_LABEL}; lower is better,"
                     " undefined where desired = 0",
    "seed_precision": f"1 / sigma (ddof=1), {SEED_LABEL}; unit 1/unit of the variable",
    "decision": "reject H0 iff pvalue_holm <= alpha (Holm over the whole family)",
    "std": "sample standard deviation, ddof=1; _deg columns about their circular mean;"
           " rotation-vector columns: of the deviations from the mean rotation, about the mean"
           " rotation's own axes (log(R_mean^-1 R_i))",
    "mean": "arithmetic mean; _deg columns: circular mean in (-180, 180]; rotation-vector"
            " columns: the rotation vector of the mean rotation (scipy Rotation.mean)",
    "effect_size": "Bonett's standardised mean difference d = (mean_a - mean_b) /"
                   " sqrt((s_a^2 + s_b^2) / 2), bias-corrected, with its CI at level"
                   " 1 - alpha (Bonett 2008, Psychol. Methods 13:99-109): no equal-variance"
                   " assumption, as Welch's test",
    "uncertainty": "GUM (JCGM 100:2008): type A = s/sqrt(n) of the samples (it holds the"
                   " instrument's random noise u_); type B = the us_ (systematic) columns,"
                   " which do not average; budget rows, u_c, nu_eff, k, U at 95 %",
}


class AnalysisError(InputError, ValueError):
    """Bad input to the analysis (table, policy, alpha, metric names): exit 2 at the CLI."""


@dataclass(frozen=True)
class GroupResult:
    """Statistics of one group; ``sections`` holds the metric sections by JSON key."""

    name: str
    condition: str
    sample: str
    n: int
    n_used: int
    n_failed: int
    failed: tuple[dict, ...]
    outliers: tuple[dict, ...]
    mean: dict
    std: dict
    normality: dict
    sections: dict = field(default_factory=dict)
    nominal: dict = field(default_factory=dict)  # the group's commanded value per variable

    def to_dict(self) -> dict:
        d = {"condition": self.condition, "sample": self.sample, "n": self.n,
             "n_used": self.n_used, "n_failed": self.n_failed, "failed": list(self.failed),
             "outliers": list(self.outliers), "mean": self.mean, "std": self.std,
             "normality": self.normality, "nominal": self.nominal}
        d.update(self.sections)
        return d


@dataclass(frozen=True)
class Comparison:
    """Welch test of one variable between two groups, with its Holm-adjusted p-value."""

    a: str
    b: str
    variable: str
    t: float | None
    df: float | None
    pvalue: float | None
    pvalue_holm: float | None
    effect_size: float | None
    effect_size_ci: tuple
    effect_size_level: float
    effect_size_estimator: str
    mean_difference: float | None
    n_a: int
    n_b: int
    reject: bool | None
    note: str | None = None

    def to_dict(self) -> dict:
        d = dict(self.__dict__)
        d["effect_size_ci"] = list(self.effect_size_ci)
        if d["note"] is None:
            d.pop("note")
        return d


@dataclass(frozen=True)
class AnalysisResult:
    """Everything ``seeprobe analyze --json`` prints for one table."""

    kind: str  # "groups" | "iso230-2"
    conditions: dict  # group name -> GroupResult
    comparisons: tuple[Comparison, ...]
    family_size: int
    alpha: float
    outlier_policy: OutlierPolicy
    metrics: tuple[str, ...]
    variables: tuple[str, ...]
    excluded: tuple[dict, ...]
    warnings: tuple[str, ...]
    iso230_2: dict | None = None  # None | {"...": figures} or {axis: figures}
    pairs: str | None = None  # the Welch family: "all" or "same-nominal" pairs of groups

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "conditions": {k: g.to_dict() for k, g in self.conditions.items()},
             "comparisons": [c.to_dict() for c in self.comparisons],
             "family_size": self.family_size, "pairs": self.pairs, "alpha": self.alpha,
             "outlier_policy": self.outlier_policy.text, "excluded": list(self.excluded),
             "metrics": list(self.metrics), "variables": list(self.variables), "labels": LABELS,
             "warnings": list(self.warnings)}
        if self.iso230_2 is not None:
            d["iso230_2"] = self.iso230_2
        return jsonable(d)


def group_name(condition: str, sample: str, several_samples: bool) -> str:
    """DESIGN.md: the condition, or ``condition/sample`` when its trials hold several samples."""
    return f"{condition}/{sample}" if several_samples else condition


def _f(v) -> float | None:
    """A finite float or None."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def check_settings(outliers: str, alpha: float, metrics=None, pairs: str = "same-nominal",
                   ) -> tuple[OutlierPolicy, tuple[str, ...]]:
    """The parsed outlier policy and metric names; :class:`AnalysisError` for a bad outlier
    policy, alpha, metric name or pairs setting (checked before any table is read)."""
    try:
        policy = parse_outlier_policy(outliers)
    except PolicyError as exc:
        raise AnalysisError(str(exc)) from None
    if not isinstance(alpha, (int, float)) or not 0 < float(alpha) < 1:
        raise AnalysisError(f"alpha {alpha!r} must lie in (0, 1)")
    if metrics is None or len(metrics) == 0:
        chosen = ALL_METRICS
    else:
        chosen = tuple(dict.fromkeys(str(m).strip().lower() for m in metrics))
        unknown = [m for m in chosen if m not in ALL_METRICS]
        if unknown:
            raise AnalysisError(f"unknown metric {unknown[0]!r} (known: {', '.join(ALL_METRICS)})")
    if pairs not in PAIRS:
        raise AnalysisError(f"pairs {pairs!r}: expected one of {', '.join(PAIRS)}")
    return policy, chosen


def _group_nominal(rows: pd.DataFrame, column: str | None, name: str, var: str,
                   warnings: list[str]) -> float | None:
    """The single commanded value of ``var`` in a group, None when absent or not unique."""
    if column is None or column not in rows:
        return None
    vals = rows[column].to_numpy(dtype=float)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return None
    if _is_angle(var):
        spread = np.abs(wrap_deg(vals - vals[0]))
    else:
        spread = np.abs(vals - vals[0])
    if np.max(spread) > 1e-9 * max(1.0, abs(float(vals[0]))):
        warnings.append(f"{name}: nominal_{var} differs between samples; nominal-based"
                        f" metrics of {var} not computed")
        return None
    return float(vals[0])


def analyze_table(table: pd.DataFrame, *, outliers: str = DEFAULT_POLICY, alpha: float = 0.05,
                  metrics: Sequence[str] | None = None, pairs: str = "same-nominal",
                  source: str = "table", kind: str | None = None) -> AnalysisResult:
    """Analyse a long measurement table or an ISO 230-2 data set.

    Parameters
    ----------
    table : the long table (DESIGN.md), e.g. ``seeprobe.store.samples_table`` or a CSV.
    outliers : outlier policy text (see :mod:`seeprobe.stats.outliers`).
    alpha : significance level of every test decision (reject iff p <= alpha).
    metrics : subset of :data:`ALL_METRICS`; None or empty = all that apply.
    pairs : ``"all"``: Welch tests for every pair of groups sharing a sample name;
        ``"same-nominal"``: only pairs that also share the commanded (nominal) pose, e.g.
        the three masses at one pose (a test between different commanded poses answers
        nothing and only enlarges the Holm family).
    source : name used in error messages (the file name).
    kind : the protocol kind the table comes from: picks its declared position and
        orientation columns (:data:`POSE_COLUMNS`); None for a bare table.

    Raises
    ------
    AnalysisError
        Bad table, policy, alpha or metric name (one-line message).
    """
    policy, chosen = check_settings(outliers, alpha, metrics, pairs)
    alpha = float(alpha)
    try:
        df, spec = validate_table(table, source)
    except TableError as exc:
        raise AnalysisError(str(exc)) from None
    warnings = list(spec.warnings)
    if spec.kind == "iso230-2":
        return _analyze_iso230(df, policy, alpha, chosen, metrics, warnings, source)
    if metrics and "iso230-2" in chosen:
        warnings.append("metric iso230-2 needs an ISO 230-2 data set"
                        " (target_mm, direction, cycle, actual_mm); not computed")
    chosen = tuple(m for m in chosen if m != "iso230-2")

    groups: dict[str, GroupResult] = {}
    used_values: dict[str, pd.DataFrame] = {}
    excluded: list[dict] = []
    order = list(dict.fromkeys(df["condition"]))
    for condition in order:
        part = df[df["condition"] == condition]
        samples = list(dict.fromkeys(part["sample"]))
        several = len(samples) > 1
        for sample in samples:
            rows = part[part["sample"] == sample]
            name = group_name(condition, sample, several)
            result, used = _analyze_group(name, condition, sample, rows, spec, policy, alpha,
                                          chosen, warnings, kind)
            groups[name] = result
            used_values[name] = used
            excluded.extend({"group": name, "trial": o["trial"], "sample": o["sample"]}
                            for o in _unique_samples(result.outliers))
    if pairs == "same-nominal" and not spec.nominal:
        warnings.append("pairs same-nominal: the table has no nominal_ columns; every pair"
                        " compared")
        pairs = "all"
    comparisons = _compare(groups, used_values, spec.value_columns, alpha, pairs)
    family = sum(1 for c in comparisons if c.pvalue is not None)
    chi_skipped = [g for g in groups.values()
                   if any(v.get("chi2", {}).get("pvalue") is None and v.get("chi2", {}).get("note")
                          for v in g.normality.values())]
    if chi_skipped:
        warnings.append(
            f"chi-squared normality test not done in {len(chi_skipped)} group(s): too few"
            " points for dof >= 1 with expected counts >= 5 (Shapiro-Wilk is reported)")
    return AnalysisResult("groups", groups, tuple(comparisons), family, alpha, policy, chosen,
                          spec.value_columns, tuple(excluded), tuple(warnings), pairs=pairs)


def _unique_samples(outliers) -> list[dict]:
    seen: dict[tuple, dict] = {}
    for o in outliers:
        seen.setdefault((o["trial"], o["sample"]), o)
    return list(seen.values())


def _analyze_iso230(df, policy, alpha, chosen, metrics, warnings, source) -> AnalysisResult:
    others = [m for m in chosen if m != "iso230-2"]
    if metrics and others:
        warnings.append(f"metric(s) {', '.join(others)} do not apply to an ISO 230-2 data set")
    if metrics and "iso230-2" not in chosen:
        warnings.append("an ISO 230-2 data set: only the iso230-2 metric applies; computed")
    if policy.text != DEFAULT_POLICY and policy.method != "none":
        warnings.append("ISO 230-2 figures use every approach: the outlier policy is not"
                        " applied to an ISO 230-2 data set")
    try:
        per_axis = iso230_2_table(df)
    except ValueError as exc:
        raise AnalysisError(f"{source}: {exc}") from None
    for axis, res in per_axis.items():
        warnings.extend((f"axis {axis}: " if axis else "") + w for w in res.warnings)
    figures = per_axis[None].to_dict() if None in per_axis else {
        k: v.to_dict() for k, v in per_axis.items()}
    return AnalysisResult("iso230-2", {}, (), 0, alpha, policy, ("iso230-2",),
                          ("actual_mm",), (), tuple(warnings), iso230_2=figures)


def pose_columns(variables, kind: str | None = None) -> tuple[list[str], list[str]]:
    """The declared position and orientation columns of ``kind`` present in ``variables``.

    Examples
    --------
    >>> pose_columns(["x_mm", "y_mm", "theta_deg", "t_x_mm"])
    (['x_mm', 'y_mm'], ['theta_deg'])
    """
    for position, orientation in POSE_COLUMNS.get(kind) or POSE_COLUMNS[None]:
        if all(v in variables for v in position):
            return list(position), [v for v in orientation if v in variables]
    return [], []


def _local_rotations(rotvec_deg: np.ndarray, reference: Rotation | None = None):
    """Deviations from the mean rotation about its own axes, log(R_mean^-1 R_i) in degrees
    (small, so per-axis statistics hold even near 180 deg); returns (R_mean, deviations)."""
    R = Rotation.from_rotvec(rotvec_deg, degrees=True)
    R_mean = R.mean() if reference is None else reference
    return R_mean, (R_mean.inv() * R).as_rotvec(degrees=True).reshape(-1, 3)


def _failed_samples(rows: pd.DataFrame, variables: list[str]) -> tuple[pd.Series, list[dict]]:
    """The rows not measured (status, or an empty value) and why, one dict per sample."""
    failed_mask = (rows["status"] != "ok") | rows[variables].isna().any(axis=1)
    failed = []
    for i in rows.index[failed_mask]:
        r = rows.loc[i]
        missing = [c for c in variables if pd.isna(r[c])]
        reason = r["reason"] or ("status " + r["status"] if r["status"] != "ok"
                                 else "empty value in " + ", ".join(missing))
        failed.append({"trial": int(r["trial"]), "sample": r["sample"], "reason": reason})
    return failed_mask, failed


def _flag_outliers(name: str, ok: pd.DataFrame, X: np.ndarray, variables: list[str],
                   policy: OutlierPolicy, warnings: list[str]) -> tuple[np.ndarray, list[dict]]:
    """Samples the policy flags (on any variable), and one record per flag."""
    flagged = np.zeros(len(ok), dtype=bool)
    outliers: list[dict] = []
    trials = ok["trial"].to_numpy()
    sample_names = ok["sample"].to_numpy()
    if policy.method in ("chebyshev", "chebyshev-unimodal"):
        if len(ok) < 3:
            if len(ok):
                warnings.append(f"{name}: n = {len(ok)} < 3, outlier detection not done")
            return flagged, outliers
        unimodal = policy.method == "chebyshev-unimodal"
        for j, v in enumerate(variables):
            mask = chebyshev_mask(X[:, j], policy.p1, policy.p2, unimodal=unimodal)
            lo, hi = chebyshev_limits(X[:, j], policy.p1, policy.p2, unimodal=unimodal)
            for i in np.flatnonzero(mask):
                outliers.append({"trial": int(trials[i]), "sample": str(sample_names[i]),
                                 "variable": v, "value": float(ok[v].iloc[i]),
                                 "limits": [lo, hi]})
            flagged |= mask
    elif policy.method == "mahalanobis":
        mask, d2, threshold = mahalanobis_mask(X, policy.alpha)
        if not math.isfinite(threshold):
            if len(ok):
                warnings.append(f"{name}: n = {len(ok)} too small for {len(variables)}-D"
                                " Mahalanobis outlier detection; not done")
        else:
            for i in np.flatnonzero(mask):
                outliers.append({"trial": int(trials[i]), "sample": str(sample_names[i]),
                                 "variable": "mahalanobis_d2", "value": float(d2[i]),
                                 "threshold": threshold, "variables": list(variables)})
        flagged |= mask
    return flagged, outliers


def _seed_accuracy(v: str, nominal: float | None, mean: float | None) -> float | None:
    """The seed report's accuracy |d - x|/|d| of one variable (angles wrapped)."""
    if nominal is None or mean is None:
        return None
    desired = float(wrap_deg(nominal)) if _is_angle(v) else nominal
    attained = desired + (float(wrap_deg(mean - desired)) if _is_angle(v) else mean - desired)
    return _f(seed_accuracy(desired, attained))


def _pca_section(used: pd.DataFrame, pos_vars: list[str]) -> dict | None:
    """PCA and the 95 % prediction / confidence ellipses of the positions."""
    p = len(pos_vars)
    if p < 2 or len(used) <= p:
        return None
    P = used[pos_vars].to_numpy()
    return {**pca(P, tuple(pos_vars)).to_dict(),
            "prediction_ellipse": scatter_ellipse(P, 0.95, "prediction").to_dict(),
            "confidence_ellipse": scatter_ellipse(P, 0.95, "confidence").to_dict()}


def _hotelling_section(used: pd.DataFrame, variables: list[str], nominal: dict,
                       alpha: float) -> dict | None:
    """Hotelling's T² of "mean = nominal" over the variables that have a nominal."""
    hv = [v for v in variables if nominal[v] is not None]
    if not hv or not len(used):
        return None
    return hotelling_one_sample(used[hv].to_numpy(), [nominal[v] for v in hv], alpha,
                                tuple(hv)).to_dict()


def _location_spread(name: str, U: np.ndarray, variables: list[str], rot, local, R_mean,
                     warnings: list[str]) -> tuple[dict, dict, dict]:
    """Mean, standard deviation and normality of each variable over the used samples
    (circular for angles; a rotation vector about its mean rotation)."""
    n_used = len(U)
    mean, std, normal = {}, {}, {}
    mean_rotvec = R_mean.as_rotvec(degrees=True) if local is not None else None
    for j, v in enumerate(variables):
        col = U[:, j] if local is None or v not in rot else local[:, rot.index(v)]
        if local is not None and v in rot:
            mean[v] = _f(mean_rotvec[rot.index(v)])
            std[v] = _f(np.std(col, ddof=1)) if n_used >= 2 else None
        elif _is_angle(v):
            mean[v] = _f(circular_mean_deg(col))
            std[v] = _f(circular_sample_std_deg(col))
        else:
            mean[v] = _f(np.mean(col)) if n_used else None
            std[v] = _f(np.std(col, ddof=1)) if n_used >= 2 else None
        if n_used >= 2 and std[v] == 0.0:
            warnings.append(f"{name}: {v} is constant; tests that need a spread are null")
        normal[v] = normality(col).to_dict()
    return mean, std, normal


def _iso9283_section(used: pd.DataFrame, pos_vars: list[str], ang_vars: list[str],
                     nominal: dict, rot, local, R_mean) -> dict | None:
    """ISO 9283 AP/RP of the positions (and orientations; a rotation vector is taken in the
    mean rotation's frame)."""
    if not pos_vars or len(used) < 2:
        return None
    P = used[pos_vars].to_numpy()
    nom_p = [nominal[v] for v in pos_vars]
    nom_p = None if any(x is None for x in nom_p) else nom_p
    O = used[ang_vars].to_numpy() if ang_vars else None
    nom_o = [nominal[v] if nominal[v] is not None else math.nan for v in ang_vars]
    if rot and local is not None and set(rot) <= set(ang_vars):
        # rotations in the mean rotation's frame: deviations, nominal as seen from it
        O = local
        ang_vars = list(rot)
        nom = [nominal[v] for v in rot]
        nom_o = ([math.nan] * 3 if any(x is None for x in nom) else
                 list(_local_rotations(np.asarray([nom], float), R_mean)[1][0]))
    return iso9283(P, tuple(pos_vars), nom_p, O, tuple(ang_vars), nom_o,
                   unit=unit_of(pos_vars[0]) or "").to_dict()


def _uncertainty(v: str, used: pd.DataFrame, inst_rows: pd.DataFrame, spec, mean: float | None,
                 rot, local) -> dict:
    """The GUM statement of one variable's mean, with its budget."""
    col_u = spec.instrument_u.get(v)
    inst = inst_rows[col_u].to_numpy(dtype=float) if col_u else None
    values = used[v].to_numpy() if local is None or v not in rot else local[:, rot.index(v)]
    res = gum_uncertainty(values, inst, 0.95, unit_of(v) or "",
                          systematic=_systematic(inst_rows, spec, v))
    if _is_angle(v) and mean is not None:  # the circular mean is the estimate
        res = dataclasses.replace(res, value=mean)
    out = res.to_dict()
    if local is not None and v in rot:
        out["note"] = "u about the mean rotation's own axes (rotation, not independent angles)"
    return out


def _analyze_group(name, condition, sample, rows, spec, policy, alpha, chosen, warnings,
                   kind=None):
    n = len(rows)
    # Variables that exist in this group (a column empty in all its rows does not apply).
    variables = [c for c in spec.value_columns if rows[c].notna().any()]
    if not variables:
        variables = list(spec.value_columns)
    elif len(variables) < len(spec.value_columns):
        absent = [c for c in spec.value_columns if c not in variables]
        warnings.append(f"{name}: no value in {', '.join(absent)}; not analysed in this group")
    failed_mask, failed = _failed_samples(rows, variables)
    if failed:
        warnings.append(f"{name}: {len(failed)} failed measurement(s) left out"
                        f" (trial {failed[0]['trial']}: {failed[0]['reason']}"
                        + (", ..." if len(failed) > 1 else "") + ")")
    ok = rows[~failed_mask]
    # Angles are unwrapped about the group's circular mean so that +-180 deg is contiguous.
    X = ok[variables].to_numpy(dtype=float).copy()
    for j, v in enumerate(variables):
        if _is_angle(v) and len(X):
            centre = circular_mean_deg(X[:, j])
            if math.isfinite(centre):
                X[:, j] = unwrap_about_deg(X[:, j], centre)
    rot = _rotvec_columns(variables)
    rot_idx = [variables.index(v) for v in rot] if rot else []
    if rot and len(ok):  # outliers of a rotation: its deviation from the mean, not its rotvec
        X[:, rot_idx] = _local_rotations(ok[list(rot)].to_numpy(dtype=float))[1]
    flagged, outliers = _flag_outliers(name, ok, X, variables, policy, warnings)
    keep = ~flagged
    U = X[keep]
    used = pd.DataFrame(U, columns=variables)
    n_used = int(keep.sum())
    R_mean = local = None
    if rot and n_used:
        raw = ok[list(rot)].to_numpy(dtype=float)[keep]
        used[list(rot)] = raw  # comparisons take deviations about their common mean
        R_mean, local = _local_rotations(raw)
    mean, std, normal = _location_spread(name, U, variables, rot, local, R_mean, warnings)
    if 0 < n_used < 3:
        warnings.append(f"{name}: n_used = {n_used} < 3; normality and tests are null")
    elif n_used == 0:
        warnings.append(f"{name}: no usable sample")
    sections: dict = {}
    nominal = {v: _group_nominal(ok, spec.nominal.get(v), name, v, warnings) for v in variables}
    commanded = {v: nominal[v] for v in variables if v in spec.nominal}  # as the table says
    if rot and n_used:
        sections["orientation"] = _orientation(ok[keep][list(rot)].to_numpy(dtype=float),
                                               rot, [nominal[v] for v in rot])
        mean.update(zip(rot, sections["orientation"]["mean_rotvec_deg"], strict=True))
    # Nominal angles expressed near the unwrapped data so differences are small.
    for v in variables:
        if rot and v in rot:
            continue
        if _is_angle(v) and nominal[v] is not None and mean[v] is not None:
            nominal[v] = float(unwrap_about_deg(nominal[v], mean[v]))
    if "seed" in chosen:
        sections["seed_accuracy"] = {v: _seed_accuracy(v, nominal[v], mean[v])
                                     for v in variables}
        sections["seed_precision"] = {v: _f(seed_precision(std[v])) for v in variables}
    pos_vars, ang_vars = pose_columns(variables, kind)
    if "iso9283" in chosen:
        sections["iso9283"] = _iso9283_section(used, pos_vars, ang_vars, nominal, rot, local,
                                               R_mean)
    if "iso5725" in chosen:
        sections["iso5725"] = {v: iso5725(used[v].to_numpy(), nominal[v], 1 - alpha).to_dict()
                               for v in variables}
    if "uncertainty" in chosen:
        sections["uncertainty"] = {v: _uncertainty(v, used, ok[keep], spec, mean[v], rot, local)
                                   for v in variables}
    if "pca" in chosen:
        sections["pca"] = _pca_section(used, pos_vars)
    if "hotelling" in chosen:
        sections["hotelling"] = _hotelling_section(used, variables, nominal, alpha)
    return (GroupResult(name, condition, sample, n, n_used, len(failed), tuple(failed),
                        tuple(outliers), mean, std, normal, sections, commanded), used)


def _systematic(rows: pd.DataFrame, spec, v: str) -> list[tuple[str, float]]:
    """The type-B term of ``v`` from its ``us_`` column: common to every sample (fully
    correlated), so the mean's systematic u is the mean of the samples' ``us_``."""
    col = spec.systematic_u.get(v)
    if col is None:
        return []
    us = rows[col].to_numpy(dtype=float)
    us = us[np.isfinite(us)]
    if not us.size:
        return []
    return [(f"systematic, common to the run ({col})", float(np.mean(us)))]


#: Column triplets read as a rotation vector in degrees (DESIGN.md: rx_deg, ry_deg, rz_deg).
ROTVEC_TRIPLETS = (("rx_deg", "ry_deg", "rz_deg"), ("rvec_x_deg", "rvec_y_deg", "rvec_z_deg"))


def _rotvec_columns(variables) -> tuple[str, str, str] | None:
    for triplet in ROTVEC_TRIPLETS:
        if all(v in variables for v in triplet):
            return triplet
    return None


def _orientation(rotvec_deg: np.ndarray, columns, nominal) -> dict:
    """3-D orientation statistics of rotation vectors (deg): the mean through
    ``Rotation.mean``, the angles of each sample from it, and the error to the nominal
    (norm of the rotation vector of R_mean^-1 R_nominal, DESIGN.md / Eq. 22)."""
    R = Rotation.from_rotvec(rotvec_deg, degrees=True)
    R_mean = R.mean()
    dev = np.degrees((R_mean.inv() * R).magnitude())
    out = {
        "variables": list(columns),
        "mean_rotvec_deg": [float(v) for v in R_mean.as_rotvec(degrees=True)],
        "deviation_deg": {"mean": float(dev.mean()),
                          "std": float(dev.std(ddof=1)) if dev.size >= 2 else None,
                          "max": float(dev.max())},
        "RP_deg": float(dev.mean() + 3 * dev.std(ddof=1)) if dev.size >= 2 else None,
        "error_to_nominal_deg": None,
    }
    if all(v is not None for v in nominal):
        R_nominal = Rotation.from_rotvec(np.asarray(nominal, dtype=float), degrees=True)
        out["error_to_nominal_deg"] = float(np.degrees((R_mean.inv() * R_nominal).magnitude()))
    return out


def _same_nominal(ga: GroupResult, gb: GroupResult) -> bool:
    keys = [v for v in ga.nominal if v in gb.nominal]
    if not keys or any(ga.nominal[v] is None or gb.nominal[v] is None for v in keys):
        return False
    return all(abs(float(wrap_deg(ga.nominal[v] - gb.nominal[v])) if _is_angle(v)
                   else ga.nominal[v] - gb.nominal[v]) <= 1e-9 * max(1.0, abs(ga.nominal[v]))
               for v in keys)


def _compare(groups: dict, used: dict, value_columns, alpha: float,
             pairs: str = "all") -> list[Comparison]:
    """Welch tests for each pair of groups that share a sample name, each shared variable."""
    raw = []
    names = list(groups)
    for a, b in itertools.combinations(names, 2):
        ga, gb = groups[a], groups[b]
        if ga.sample != gb.sample:
            continue
        if pairs == "same-nominal" and not _same_nominal(ga, gb):
            continue
        for v in value_columns:
            if v not in used[a] or v not in used[b]:
                continue
            xa, xb = used[a][v].to_numpy(), used[b][v].to_numpy()
            rot = _rotvec_columns(list(used[a].columns))
            if rot and v in rot and set(rot) <= set(used[b].columns):
                # both groups about their common mean rotation, on its axes
                ra, rb = used[a][list(rot)].to_numpy(), used[b][list(rot)].to_numpy()
                R_ref = Rotation.from_rotvec(np.vstack([ra, rb]), degrees=True).mean()
                j = rot.index(v)
                xa = _local_rotations(ra, R_ref)[1][:, j]
                xb = _local_rotations(rb, R_ref)[1][:, j]
            elif _is_angle(v):  # express both about one centre so the difference is wrapped
                centre = circular_mean_deg(np.concatenate([xa, xb]))
                if math.isfinite(centre):
                    xa = unwrap_about_deg(xa, centre)
                    xb = unwrap_about_deg(xb, centre)
            raw.append((a, b, v, welch_test(xa, xb, 1 - alpha)))
    adjusted, _ = holm([r[3].pvalue for r in raw], alpha)
    out = []
    for (a, b, v, w), p_adj in zip(raw, adjusted, strict=True):
        p_h = _f(p_adj)
        e = w.effect
        out.append(Comparison(a, b, v, _f(w.t), _f(w.df), _f(w.pvalue), p_h, _f(e.d),
                              (_f(e.ci_low), _f(e.ci_high)), e.level, e.estimator,
                              _f(w.mean_difference), w.n_a, w.n_b,
                              None if p_h is None else bool(p_h <= alpha), w.note))
    return out
