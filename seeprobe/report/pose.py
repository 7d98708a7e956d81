"""Sections of a pose study (NXT runs, youBot placements): maps, distributions, tables.

The measurement and frames tables arrive normalised (``build.normalise_table``: the unit
columns are numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from seeprobe.conventions import circular_mean_deg, is_angle, unwrap_about_deg, wrap_deg
from seeprobe.report import figures
from seeprobe.report.document import ReportDocument
from seeprobe.report.formatting import (
    dig,
    format_measurement,
    format_number,
    format_pvalue,
    format_statistic,
    format_uncertainty,
    format_value,
    is_finite_number,
    label,
    printed_unit,
    split_unit,
)
from seeprobe.report.provenance import flatten

KEY_COLUMNS = ("condition", "trial", "sample", "status", "reason", "frame")
_PREFIXES = ("nominal_", "true_", "u_")
HEADING_STEMS = ("theta", "heading", "yaw", "rz", "psi", "c")


def value_columns(table: pd.DataFrame) -> list[str]:
    """Unit-suffixed measured columns (not keys, nominal, truth or instrument uncertainty)."""
    return [
        c for c in table.columns
        if c not in KEY_COLUMNS and not c.startswith(_PREFIXES) and printed_unit(c) is not None
    ]


def group_tables(table: pd.DataFrame, names: list[str] | None = None) -> dict[str, pd.DataFrame]:
    """Rows of each analysis group: named ``condition`` when its trials have one sample,
    else ``condition/sample`` (DESIGN.md), matched to the analysis' own group names."""
    groups: dict[str, pd.DataFrame] = {}
    known = set(names or [])
    for condition, rows in table.groupby("condition", sort=False):
        samples = list(dict.fromkeys(rows["sample"].astype(str))) if "sample" in rows else []
        if len(samples) <= 1 and (not known or str(condition) in known):
            groups[str(condition)] = rows
            continue
        for sample in samples:
            name = f"{condition}/{sample}"
            if not known or name in known:
                groups[name] = rows[rows["sample"].astype(str) == sample]
    if names:  # the analysis' order
        groups = {n: groups[n] for n in names if n in groups}
    return groups


def excluded_mask(rows: pd.DataFrame, outliers: list[dict] | None) -> np.ndarray:
    """True for rows the analysis left out as outliers (any variable)."""
    mask = np.zeros(len(rows), dtype=bool)
    for o in outliers or []:
        hit = np.ones(len(rows), dtype=bool)
        if "trial" in o and o["trial"] is not None:
            hit &= rows["trial"].to_numpy() == o["trial"]
        if "sample" in o and o["sample"] is not None and "sample" in rows:
            hit &= rows["sample"].astype(str).to_numpy() == str(o["sample"])
        mask |= hit
    return mask


def used_mask(rows: pd.DataFrame, outliers: list[dict] | None) -> np.ndarray:
    """True for rows the statistics used: neither failed nor left out as outliers."""
    used = ~excluded_mask(rows, outliers)
    if "status" in rows:
        used &= rows["status"].astype(str).to_numpy() != "failed"
    return used


def _nominal(rows: pd.DataFrame, column: str) -> float | None:
    col = f"nominal_{column}"
    if col not in rows:
        return None
    values = rows[col].dropna()
    return float(values.iloc[0]) if len(values) else None


def _planar_columns(columns: list[str]) -> tuple[str, str, str | None] | None:
    """The x, y and heading columns of a planar pose, if the table has them."""
    xs = [c for c in columns if split_unit(c)[0] in ("x", "t_x")]
    ys = [c for c in columns if split_unit(c)[0] in ("y", "t_y")]
    if not xs or not ys:
        return None
    heading = next((c for c in columns if is_angle(c) and split_unit(c)[0] in HEADING_STEMS),
                   None)
    return xs[0], ys[0], heading


def pose_groups(groups: dict[str, pd.DataFrame], analysis: dict) -> list[figures.PoseGroup]:
    columns = value_columns(next(iter(groups.values()))) if groups else []
    planar = _planar_columns(columns)
    if planar is None:
        return []
    xc, yc, hc = planar
    out = []
    for name, rows in groups.items():
        doc = dig(analysis, "conditions", name) or {}
        x, y = rows[xc].to_numpy(dtype=float), rows[yc].to_numpy(dtype=float)
        theta = rows[hc].to_numpy(dtype=float) if hc else None
        out.append(figures.PoseGroup(
            name=name, x_mm=x, y_mm=y, theta_deg=theta,
            excluded=excluded_mask(rows, doc.get("outliers")),
            nominal_x_mm=_nominal(rows, xc), nominal_y_mm=_nominal(rows, yc),
            nominal_theta_deg=_nominal(rows, hc) if hc else None,
            units=(printed_unit(xc) or "mm", printed_unit(yc) or "mm"),
            labels=(label(xc, unit=False), label(yc, unit=False)),
        ))
    return out


# -- tables ------------------------------------------------------------------------------

def _test_cell(result: Any, stat_symbol: str, notes: list[str]) -> str:
    """``"W = 0.964, p = 0.62"``; a test not done refers to its reason in ``notes``."""
    if not isinstance(result, dict):
        return "—"
    if result.get("note") and not is_finite_number(result.get("statistic")):
        note = str(result["note"])
        if note not in notes:
            notes.append(note)
        return f"not done [{notes.index(note) + 1}]"
    parts = []
    if is_finite_number(result.get("statistic")):
        parts.append(f"{stat_symbol} = {format_statistic(result['statistic'])}")
    if is_finite_number(result.get("dof")):
        parts.append(f"dof = {format_number(result['dof'])}")
    if is_finite_number(result.get("pvalue")):
        parts.append(f"p = {format_pvalue(result['pvalue'])}")
    return ", ".join(parts) if parts else "—"


def condition_table_rows(doc: dict, rows: pd.DataFrame, columns: list[str],
                         notes: list[str]) -> list[list[str]]:
    """Rows of one group's statistics table (quantities down, variables across); reasons
    for tests not done are appended to ``notes``."""
    mean, std = doc.get("mean") or {}, doc.get("std") or {}
    unc = doc.get("uncertainty") or {}
    norm = doc.get("normality") or {}
    acc, prec = doc.get("seed_accuracy") or {}, doc.get("seed_precision") or {}
    out: list[list[str]] = []

    def row(title: str, fn) -> None:
        cells = [fn(c) for c in columns]
        if any(c not in ("—", "") for c in cells):
            out.append([title, *cells])

    def U(c):  # noqa: N802 - the GUM's symbol
        return dig(unc, c, "U")

    row("Nominal", lambda c: format_value(_nominal(rows, c), U(c) or std.get(c)))
    row("Mean ± U", lambda c: format_measurement(mean.get(c), U(c)) if is_finite_number(U(c))
        else format_number(mean.get(c), 6))
    row("Coverage factor k (ν_eff)", lambda c: _k_cell(unc.get(c)))
    row("Standard uncertainty u of the mean", lambda c: format_uncertainty(dig(unc, c, "u")))
    row("u_A: type A part (scatter, s/√n)", lambda c: format_uncertainty(dig(unc, c, "u_A")))
    row("u_B: type B part (instrument)", lambda c: format_uncertainty(dig(unc, c, "u_B")))
    row("Standard deviation s (n − 1)", lambda c: format_uncertainty(std.get(c)))

    def deviation(c):
        m, nom = mean.get(c), _nominal(rows, c)
        if not (is_finite_number(m) and is_finite_number(nom)):
            return "—"
        d = float(m) - float(nom)
        if is_angle(c):
            d = wrap_deg(d)
        return format_value(d, U(c) or std.get(c))

    row("Mean − nominal", deviation)
    row("Seed accuracy |d − x̄|/|d| (1, seed's definition)",
        lambda c: format_number(acc.get(c), 3))
    row("Seed precision 1/s (1/unit, seed's definition)",
        lambda c: format_number(prec.get(c), 3))
    row("Shapiro–Wilk", lambda c: _test_cell(dig(norm, c, "shapiro"), "W", notes))
    row("Anderson–Darling", lambda c: _test_cell(dig(norm, c, "anderson"), "A²", notes))
    row("χ² goodness of fit (bins merged to expected ≥ 5)",
        lambda c: _test_cell(dig(norm, c, "chi2"), "χ²", notes))
    return out


def _nu_text(nu: Any) -> str:
    if nu is None or (isinstance(nu, float) and math.isinf(nu)):
        return "∞"
    if not is_finite_number(nu):
        return "—"
    return str(int(nu)) if float(nu).is_integer() else format_number(float(nu), 3)


def budget_rows(doc: dict, columns: list[str]) -> tuple[list[list[str]], list[str]]:
    """Rows of one group's uncertainty budget (every variable: its components, then u_c,
    ν_eff, k and U) and the notes of what is not included."""
    unc = doc.get("uncertainty") or {}
    out: list[list[str]] = []
    missing: dict[str, list[str]] = {}
    for c in columns:
        u = unc.get(c)
        if not isinstance(u, dict):
            continue
        for r in u.get("budget") or []:
            out.append([label(c), str(r.get("name", "—")), str(r.get("type", "—")),
                        format_uncertainty(r.get("u")), format_number(r.get("sensitivity"), 3),
                        format_uncertainty(r.get("contribution")), _nu_text(r.get("nu")),
                        "yes" if r.get("averages") else "no"])
        out.append([label(c), "combined u_c; ν_eff; k; expanded U", "",
                    format_uncertainty(u.get("u_c")), "", f"U = {format_uncertainty(u.get('U'))}",
                    _nu_text(u.get("nu_eff")),
                    f"k = {format_number(u.get('k'), 3)}" if is_finite_number(u.get("k"))
                    else ""])
        for item in u.get("not_included") or []:
            missing.setdefault(str(item), []).append(label(c))
    notes = [f"Not included ({', '.join(cols)}): {item}" for item, cols in missing.items()]
    return out, notes


def add_budget_table(doc: ReportDocument, title: str, d: dict, columns: list[str]) -> None:
    """The GUM uncertainty budget of ``d`` (DESIGN.md: every statement with its budget)."""
    rows, notes = budget_rows(d, columns)
    if rows:
        doc.table(["Variable (unit)", "Component", "Type", "u (unit)", "Sensitivity c",
                   "|c|·u (unit)", "ν", "Averages over samples"], rows, title,
                  first_col_bold=True, notes=notes)


def _k_cell(u: Any) -> str:
    if not isinstance(u, dict) or not is_finite_number(u.get("k")):
        return "—"
    return f"{format_number(float(u['k']), 3)} ({_nu_text(u.get('nu_eff'))})"


def iso9283_label(key: str) -> str:
    """A flattened ISO 9283 key as a header: ``AP.x_mm`` → ``AP_x (mm)``."""
    parent, _, leaf = key.rpartition(".")
    stem, unit = split_unit(leaf)
    unit_text = f" ({unit})" if unit else ""
    if parent in ("AP", "AP_orientation", "RP_orientation"):
        return f"{parent.split('_')[0]}_{label(leaf, unit=False)}{unit_text}"
    if parent:  # barycentre
        return f"{parent} {label(leaf, unit=False)}{unit_text}"
    names = {"l_mean": "l̄", "n": "n (samples)"}
    return f"{names.get(stem, stem)}{unit_text}"


_ISO9283_ORDER = ("n", "AP_P", "AP.", "l_mean", "S_l", "RP_l", "AP_orientation.",
                  "RP_orientation.", "barycentre.")


def iso9283_rows(conditions: dict[str, dict]) -> tuple[list[str], list[list[str]]]:
    """ISO 9283 figures of every group, flattened: keys down, groups across. A row in µm
    whose values reach 10 mm (a barycentre) is written in mm."""
    per_group = {g: {k: v for k, v in flatten(d.get("iso9283") or {}) if is_finite_number(v)}
                 for g, d in conditions.items()}
    keys = list(dict.fromkeys(k for d in per_group.values() for k in d))

    def rank(k: str) -> int:
        return next((i for i, p in enumerate(_ISO9283_ORDER) if k.startswith(p)),
                    len(_ISO9283_ORDER))

    keys.sort(key=rank)
    groups = [g for g, d in per_group.items() if d]
    rows = []
    for k in keys:
        values = [per_group[g].get(k) for g in groups]
        if k.endswith("_um") and max(abs(v) for v in values if v is not None) >= 1e4:
            k_mm = k[:-3] + "_mm"
            rows.append([iso9283_label(k_mm), *[format_number(None if v is None else v / 1e3, 7)
                                                for v in values]])
        else:
            rows.append([iso9283_label(k), *[format_number(v, 4) for v in values]])
    return groups, rows


def iso9283_notes(conditions: dict[str, dict]) -> list[str]:
    """The analysis' ISO 9283 notes (``n = 20: ISO 9283 (7.1) measures each pose over 30
    cycles``), once each with the groups they concern."""
    by_note: dict[str, list[str]] = {}
    for g, d in conditions.items():
        note = (d.get("iso9283") or {}).get("note")
        if note:
            by_note.setdefault(str(note), []).append(g)
    return [f"{note} ({', '.join(gs) if len(gs) < len(conditions) else 'every group'})."
            for note, gs in by_note.items()]


def iso5725_rows(conditions: dict[str, dict]) -> list[list[str]]:
    """ISO 5725 trueness (bias with its CI) and precision (s_r, r) per group and variable."""
    out = []
    for g, d in conditions.items():
        for var, r in (d.get("iso5725") or {}).items():
            if not isinstance(r, dict):
                continue
            ci = r.get("bias_ci") or [None, None]
            s_r = r.get("s_r")
            sig = r.get("bias_significant")
            out.append([g, label(var), format_value(r.get("bias"), s_r),
                        f"[{format_value(ci[0], s_r)}, {format_value(ci[1], s_r)}]",
                        "—" if sig is None else ("yes" if sig else "no"),
                        format_uncertainty(s_r), format_uncertainty(r.get("r_limit"))])
    return out


def r_factor_text(conditions: dict[str, dict]) -> str:
    """The factor of ISO 5725's repeatability limit r = f·s_r as the analysis used it
    (z_0.975·√2 = 2.772, which ISO 5725-6 rounds to 2.8), read back from its numbers."""
    for d in conditions.values():
        for r in (d.get("iso5725") or {}).values():
            if isinstance(r, dict) and is_finite_number(r.get("r_limit")) and \
                    is_finite_number(r.get("s_r")) and r["s_r"] > 0:
                return format_number(r["r_limit"] / r["s_r"], 4)
    return "2.772"


def _decision(reject: bool | None) -> str:
    return "—" if reject is None else ("reject" if reject else "retain")


def hotelling_rows(conditions: dict[str, dict]) -> list[list[str]]:
    out = []
    for g, d in conditions.items():
        h = d.get("hotelling")
        if not isinstance(h, dict) or not is_finite_number(h.get("t2")):
            continue
        out.append([g, ", ".join(label(v) for v in h.get("variables", [])),
                    format_number(h.get("n")), format_statistic(h.get("t2"), 4),
                    format_statistic(h.get("f"), 4),
                    f"{format_number(h.get('df1'))}, {format_number(h.get('df2'))}",
                    format_pvalue(h.get("pvalue")), _decision(h.get("reject"))])
    return out


def summary_rows(conditions: dict[str, dict], columns: list[str]) -> list[list[str]]:
    """One line per group: mean ± U of every variable, ISO 9283 AP_P and RP_l (with unit)."""
    out = []
    for name, d in conditions.items():
        mean, unc = d.get("mean") or {}, d.get("uncertainty") or {}
        cells = [format_measurement(mean.get(c), dig(unc, c, "U")) if c in mean else "—"
                 for c in columns]
        iso = d.get("iso9283") or {}
        iso_cells = [next((format_number(v, 3) for k, v in iso.items()
                           if k.startswith(prefix) and is_finite_number(v)), "—")
                     for prefix in ("AP_P_", "RP_l_")]
        out.append([name, *cells, *iso_cells])
    return out


def _iso9283_tables(doc: ReportDocument, conditions: dict[str, dict], what: str) -> None:
    iso_groups, iso_rows = iso9283_rows(conditions)
    per_table = math.ceil(len(iso_groups) / max(math.ceil(len(iso_groups) / 5), 1)) or 1
    for start in range(0, len(iso_groups), per_table):  # balanced: 6 groups -> 3 + 3
        chunk = iso_groups[start:start + per_table]
        doc.table(["ISO 9283 quantity (unit)", *chunk],
                  [[r[0], *r[1 + start:1 + start + len(chunk)]] for r in iso_rows],
                  "ISO 9283 pose accuracy AP and repeatability RP (RP_l = l̄ + 3 S_l about "
                  "the barycentre)" + (f", {what} {start + 1}–{start + len(chunk)}"
                                       if len(iso_groups) > per_table else ""),
                  col_widths=[0.3, *[0.7 / len(chunk)] * len(chunk)], first_col_bold=True,
                  notes=iso9283_notes({g: conditions[g] for g in chunk}))


def add_iso9283_poses_section(doc: ReportDocument, poses: dict[str, dict]) -> None:
    """ISO 9283 figures of commanded poses (five-axis repeatability runs)."""
    doc.heading("ISO 9283 pose accuracy and repeatability")
    _iso9283_tables(doc, {p: {"iso9283": d} for p, d in poses.items() if isinstance(d, dict)},
                    "poses")


def pairs_sentence(analysis: dict) -> str:
    """Which family of Welch tests the analysis made (``analysis.pairs``)."""
    pairs = analysis.get("pairs")
    n = analysis.get("family_size", len(analysis.get("comparisons") or []))
    if pairs == "same-nominal":
        family = ("pairs of groups commanded to the same nominal pose and sharing a sample "
                  "name (analysis.pairs: same-nominal; groups with different commanded poses "
                  "are not compared, their difference is expected)")
    elif pairs == "all":
        family = ("every pair of groups sharing a sample name (analysis.pairs: all), "
                  "including groups commanded to different poses")
    else:
        family = "pairs of groups sharing a sample name"
    return (f"Welch's t-test compares {family}, each variable; Holm's correction runs over "
            f"the family of {n} tests.")


@dataclass(frozen=True)
class _PoseContext:
    """What every pose section reads: the analysis, the table split into groups."""

    analysis: dict
    table: pd.DataFrame
    frames: pd.DataFrame | None
    groups: dict[str, pd.DataFrame]
    columns: list[str]
    pgroups: list
    map_sheet_mm: tuple[float, float, float, float] | None

    @property
    def conditions(self) -> dict[str, dict]:
        return self.analysis.get("conditions") or {}

    @property
    def alpha(self) -> float:
        return self.analysis.get("alpha", 0.05)


def add_pose_sections(doc: ReportDocument, *, analysis: dict, table: pd.DataFrame,
                      frames: pd.DataFrame | None,
                      map_sheet_mm: tuple[float, float, float, float] | None = None) -> None:
    """Every section of a pose study whose data the analysis and table provide."""
    conditions: dict[str, dict] = analysis.get("conditions") or {}
    groups = group_tables(table, list(conditions) or None)
    columns = [c for c in value_columns(table)
               if any(c in (d.get("mean") or {}) for d in conditions.values())] or \
        value_columns(table)
    c = _PoseContext(analysis, table, frames, groups, columns, pose_groups(groups, analysis),
                     map_sheet_mm)
    _summary_section(doc, c)
    _overview_section(doc, c)
    _pose_map_section(doc, c)
    _group_statistics_section(doc, c)
    _distribution_section(doc, c)
    _pca_section(doc, c)
    _comparison_section(doc, c)
    _frames_section(doc, c)


def _summary_section(doc: ReportDocument, c: _PoseContext) -> None:
    """The summary table: mean ± U per variable and the ISO 9283 figures of each group."""
    conditions, columns = c.conditions, c.columns
    summary = summary_rows(conditions, columns)
    if summary:
        doc.heading("Summary of results")
        length_unit = next((printed_unit(k) for d in conditions.values()
                            for k in (d.get("iso9283") or {}) if k.startswith("AP_P_")), None)
        doc.table(["Group", *[f"{label(c)}: mean ± U" for c in columns],
                   f"ISO 9283 AP_P ({length_unit or 'unit of x'})",
                   f"ISO 9283 RP_l ({length_unit or 'unit of x'})"], summary,
                  "Mean of each variable with its expanded uncertainty U (95 %, k as stated in "
                  "the group tables) and the ISO 9283 figures of each group",
                  first_col_bold=True)


def _overview_section(doc: ReportDocument, c: _PoseContext) -> None:
    """The method, the samples per group, the failed and the excluded samples."""
    analysis, table, conditions = c.analysis, c.table, c.conditions
    alpha = c.alpha
    doc.heading("Measurements and groups")
    doc.paragraph(
        "Method. Samples are grouped by condition (and by sample within a trial). A failed "
        "measurement is counted in n failed and left out. Outliers follow the policy "
        f"'{analysis.get('outlier_policy', '—')}'; a sample flagged on any variable is left out "
        "of all of them. Normality: Shapiro–Wilk (first choice for small n), Anderson–Darling "
        "and a χ² goodness-of-fit test with bins merged until every expected count is at "
        "least 5 (dof = bins − 3). Means of headings are circular. Uncertainties follow the "
        "GUM (type A from the scatter, type B from the instrument where known). "
        f"{pairs_sentence(analysis)} H0 is rejected iff the Holm-adjusted p ≤ α = {alpha}.",
        "note", intro=True)
    overview = []
    for name, d in conditions.items():
        excluded = {(o.get("trial"), str(o.get("sample", ""))) for o in d.get("outliers") or []}
        overview.append([name, format_number(d.get("n")), format_number(d.get("n_used")),
                         format_number(d.get("n_failed")), format_number(len(excluded))])
    if overview:
        doc.table(["Group", "n (samples)", "n used", "n failed", "n excluded (outliers)"],
                  overview, "Samples per group: measured, used, failed, excluded",
                  col_widths=[0.34, 0.16, 0.16, 0.16, 0.18], first_col_bold=True)
    failed = table[table["status"].astype(str) == "failed"] if "status" in table else table[:0]
    if len(failed):
        doc.table(["Condition", "Trial", "Sample", "Reason"],
                  [[r.condition, r.trial, r.sample, r.reason or "—"]
                   for r in failed.itertuples()],
                  "Failed measurements (left out, counted in n failed)",
                  col_widths=[0.2, 0.1, 0.15, 0.55])
    outlier_rows = [
        [g, format_number(o.get("trial")), str(o.get("sample", "—")), label(o.get("variable", ""))
         if o.get("variable") else "—", format_number(o.get("value"), 6)]
        for g, d in conditions.items() for o in (d.get("outliers") or [])
    ]
    if outlier_rows:
        doc.table(["Group", "Trial", "Sample", "Flagged on variable (unit)", "Value (unit of variable)"],
                  outlier_rows,
                  f"Samples excluded as outliers ({analysis.get('outlier_policy', 'policy unknown')});"
                  " a sample flagged on any variable is left out of all of them",
                  col_widths=[0.25, 0.1, 0.15, 0.25, 0.25])


def _pose_map_section(doc: ReportDocument, c: _PoseContext) -> None:
    """All poses on the map sheet, and one panel per group."""
    pgroups, map_sheet_mm = c.pgroups, c.map_sheet_mm
    if pgroups:
        doc.progress("drawing pose maps")
        doc.heading("Poses on the map")
        doc.figure(figures.pose_map(pgroups, map_sheet_mm=map_sheet_mm),
                   ("The map sheet (grey outline) with all" if map_sheet_mm else "All")
                   + " measured poses in the map frame with heading arrows, nominal poses (+, "
                   "black arrow: nominal heading) and 95 % prediction ellipses (F-based, "
                   "estimated mean and covariance); × marks samples excluded as outliers.")
        doc.figure(figures.pose_panels(pgroups),
                   "Poses per group: samples with headings, mean (○), 95 % prediction ellipse "
                   "(solid: where 95 % of poses fall) and 95 % confidence ellipse of the mean "
                   "(dashed); + nominal pose when within the panel.")


def _group_statistics_section(doc: ReportDocument, c: _PoseContext) -> None:
    """One table per group, its GUM budget, ISO 9283 / ISO 5725 / Hotelling."""
    table, conditions, groups, columns = c.table, c.conditions, c.groups, c.columns
    alpha = c.alpha
    doc.heading("Statistics per group")
    doc.paragraph(
        "Mean ± U: expanded uncertainty of the mean (GUM), U = k·u with k from Student's t at "
        "the effective degrees of freedom ν_eff (Welch–Satterthwaite), 95 % coverage; "
        "headings use circular means. Uncertainties are given to two significant digits and "
        "values rounded to match. Seed accuracy and precision follow the seed report's own "
        "definitions and are labelled as such; they are not metrological terms.",
        "note", intro=True)
    for name, d in conditions.items():
        rows = groups.get(name, table[:0])
        cols = [c for c in columns if c in (d.get("mean") or {})] or columns
        notes: list[str] = []
        body = condition_table_rows(d, rows, cols, notes)
        excluded = sorted({o.get("trial") for o in (d.get("outliers") or [])
                           if isinstance(o.get("trial"), int)})
        excluded_text = (f"; excluded as outliers: trial{'s' if len(excluded) > 1 else ''} "
                         + ", ".join(map(str, excluded))) if excluded else ""
        if body:
            doc.table(["Quantity", *[label(c) for c in cols]], body,
                      f"Group {name}: n = {d.get('n', '—')}, used {d.get('n_used', '—')}, "
                      f"failed {d.get('n_failed', '—')}{excluded_text}",
                      col_widths=[0.3, *[0.7 / len(cols)] * len(cols)], first_col_bold=True,
                      notes=[f"[{i + 1}] {n}" for i, n in enumerate(notes)])
        add_budget_table(doc, f"Uncertainty budget of group {name} (GUM): standard "
                         "uncertainties in the unit of the variable", d, cols)

    _iso9283_tables(doc, conditions, "groups")

    rows5725 = iso5725_rows(conditions)
    if rows5725:
        doc.table(["Group", "Variable (unit)", "Bias x̄ − nominal (unit)",
                   "95 % CI of the bias (unit)", "Bias significant", "s_r (unit)",
                   f"r = {r_factor_text(conditions)} s_r (unit)"], rows5725,
                  "ISO 5725 trueness (bias against the nominal value) and repeatability "
                  "(repeatability standard deviation s_r and limit r)",
                  col_widths=[0.18, 0.1, 0.15, 0.2, 0.1, 0.12, 0.15])
    rowsT2 = hotelling_rows(conditions)
    if rowsT2:
        doc.table(["Group", "Variables (unit)", "n", "T²", "F", "df (F)", "p",
                   f"H0 mean = nominal (α = {alpha})"], rowsT2,
                  "Hotelling T² test of \"mean pose = nominal pose\" per group",
                  col_widths=[0.16, 0.2, 0.06, 0.1, 0.1, 0.09, 0.1, 0.19])


def _distribution_section(doc: ReportDocument, c: _PoseContext) -> None:
    """Histograms and normal Q-Q plots per group."""
    conditions, groups, columns = c.conditions, c.groups, c.columns
    if groups and columns:
        doc.progress("drawing distributions")
        doc.heading("Distributions: histograms and normal Q-Q plots")
        for name, rows in groups.items():
            d = conditions.get(name, {})
            used = used_mask(rows, d.get("outliers"))
            variables = {}
            for c in columns:
                v = rows[c].to_numpy(dtype=float)[used]
                if is_angle(c):
                    centre = (d.get("mean") or {}).get(c)
                    v = unwrap_about_deg(v, centre if is_finite_number(centre) else circular_mean_deg(v))
                variables[c] = v
            if any(np.isfinite(v).sum() >= 2 for v in variables.values()):
                doc.figure(figures.distribution_panels(name, variables,
                                                       {c: label(c) for c in columns}),
                           f"Group {name}: histogram of each variable with the fitted normal "
                           "density N(x̄, s²) (upper row) and its normal Q-Q plot with the "
                           "probability-plot correlation r (lower row); samples used in the "
                           "statistics only (outliers and failed samples left out).")


def _pca_section(doc: ReportDocument, c: _PoseContext) -> None:
    """The principal axes of the position scatter per group."""
    pgroups = c.pgroups
    if pgroups and any(g.used.sum() >= 3 for g in pgroups):
        doc.heading("Principal components of the position scatter")
        doc.figure(figures.pca_panels(pgroups),
                   "Centred position scatter per group with its principal axes (solid: PC1, "
                   "dashed: PC2; half-length 2·√λ) and the share of variance each explains "
                   "(in the panel title).")


def _comparison_section(doc: ReportDocument, c: _PoseContext) -> None:
    """The Welch t-tests of every compared pair."""
    analysis, alpha = c.analysis, c.alpha
    comparisons = analysis.get("comparisons") or []
    if comparisons:
        doc.heading("Pairwise comparisons (Welch t-test)")
        rows = []
        for c in comparisons:
            ci = c.get("effect_size_ci") or [None, None]
            g_text = format_number(c.get("effect_size"), 3)
            if all(map(is_finite_number, ci)):
                g_text += f" [{format_number(ci[0], 3)}, {format_number(ci[1], 3)}]"
            rows.append([label(c.get("variable", "")), c.get("a", ""), c.get("b", ""),
                         format_number(c.get("t"), 4), format_number(c.get("df"), 3),
                         format_pvalue(c.get("pvalue")), format_pvalue(c.get("pvalue_holm")),
                         g_text, _decision(c.get("reject"))])
        doc.table(["Variable (unit)", "Group a", "Group b", "t", "ν (Welch df)", "p",
                   "p (Holm)", "Bonett d [CI at 1 − α]", f"H0 at α = {alpha}"], rows,
                  f"Welch t-tests of equal means. {pairs_sentence(analysis)} H0 rejected iff "
                  f"p (Holm) ≤ α = {alpha}; effect size: Bonett's d (unequal variances)")


def _frames_section(doc: ReportDocument, c: _PoseContext) -> None:
    """The spread of a single frame against the mean of frames."""
    conditions, groups, columns, frames = c.conditions, c.groups, c.columns, c.frames
    if frames is not None and len(frames) and "frame" in frames:
        spread = frames_spread_rows(groups, frames, columns, conditions)
        if spread:
            doc.heading("Single frame against the mean of frames")
            doc.table(["Group", "Spread over samples", *[label(c) for c in columns]], spread,
                      "Standard deviation over samples of the frame mean, of a single frame "
                      "(the first of each sample), and the pooled within-sample standard "
                      "deviation of frames (camera repeatability)",
                      col_widths=[0.2, 0.3, *[0.5 / len(columns)] * len(columns)])


def _frame_spreads(frames: pd.DataFrame, column: str) -> tuple[str, str, str]:
    """One column of a group's frames: s of the per-sample frame means, s of the first
    frames and the pooled within-sample s of frames."""
    v = frames[column].to_numpy(dtype=float)
    if is_angle(column):
        v = unwrap_about_deg(v, circular_mean_deg(v))
    g = pd.Series(v, index=frames.index).groupby([frames["trial"], frames["sample"]])
    means, first = g.mean().to_numpy(dtype=float), g.first().to_numpy(dtype=float)
    within = g.var(ddof=1).to_numpy(dtype=float)
    return (format_uncertainty(np.std(means, ddof=1) if len(means) > 1 else None),
            format_uncertainty(np.std(first, ddof=1) if len(first) > 1 else None),
            format_uncertainty(math.sqrt(np.nanmean(within)) if np.isfinite(within).any()
                               else None))


def frames_spread_rows(groups: dict[str, pd.DataFrame], frames: pd.DataFrame,
                       columns: list[str], conditions: dict[str, dict]) -> list[list[str]]:
    """The seed's Table 9: spread of single frames against the spread of frame means."""
    out = []
    ok = frames[frames["status"].astype(str) == "ok"] if "status" in frames else frames
    for name, rows in groups.items():
        d = conditions.get(name, {})
        keep = used_mask(rows, d.get("outliers"))
        keys = set(zip(rows["trial"].to_numpy()[keep], rows["sample"].astype(str).to_numpy()[keep],
                       strict=True))
        condition = str(rows["condition"].iloc[0]) if len(rows) else None
        f = ok[(ok["condition"].astype(str) == condition)]
        f = f[[(t, s) in keys for t, s in zip(f["trial"], f["sample"].astype(str), strict=True)]]
        if f.empty:
            continue
        per_sample = f.groupby(["trial", "sample"], sort=True)
        n_frames = int(per_sample.size().median())
        if n_frames < 2:
            continue
        spreads = [_frame_spreads(f, c) if c in f else ("—", "—", "—") for c in columns]
        titles = (f"s of {n_frames}-frame means ({per_sample.ngroups} samples)",
                  "s of single frames (frame 1)", "pooled within-sample s of frames")
        out += [[name, title, *cells] for title, cells in
                zip(titles, zip(*spreads, strict=True), strict=True)]
    return out
