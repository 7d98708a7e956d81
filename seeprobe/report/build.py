"""Entry points: the report of a run or table, and the report of a reproduced study."""

from __future__ import annotations

import math
import platform
import re
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd

from seeprobe import __version__
from seeprobe.report.conditions import add_conclusion, add_measurement_conditions, data_origin
from seeprobe.report.document import ReportDocument, ReportInfo
from seeprobe.report.fiveaxis import add_iso230_section
from seeprobe.report.formatting import (
    column_decimals,
    decimals_for,
    format_fixed,
    format_number,
    humanize_key,
    is_finite_number,
    printed_unit,
)
from seeprobe.report.pose import add_pose_sections, value_columns
from seeprobe.report.provenance import add_provenance_appendix, provenance_rows

Progress = Callable[[str], None]

#: Titles of a table analysed without a protocol, by the document's table layout ("kind").
_TABLE_TITLES = {"iso230-2": "Accuracy and repeatability of positioning (ISO 230-2)",
                 "groups": "Pose accuracy and repeatability"}
#: ``sections(doc, analysis, table, say)``: a kind's own sections (``Kind.report_sections``)
KindSections = Callable[[ReportDocument, dict, "pd.DataFrame | None", Progress], None]


def _generated() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S")


def build_report(path: str | Path, *, analysis: dict, table: pd.DataFrame | None,
                 run: dict | None = None, frames: pd.DataFrame | None = None,
                 kind: str | None = None, kind_title: str | None = None,
                 kind_sections: KindSections | None = None, title: str | None = None,
                 source: str | None = None,
                 map_sheet_mm: tuple[float, float, float, float] | None = None,
                 progress: Progress | None = None) -> ReportInfo:
    """Write the PDF report of one run (or one measurement table) to ``path``.

    Parameters
    ----------
    path : the PDF to write; written atomically (temporary file, then renamed).
    analysis : the analysis document, as ``analyze --json`` prints it (keys:
        ``conditions``, ``comparisons``, ``family_size``, ``alpha``, ``outlier_policy``,
        ``warnings``, ``iso230_2``; five-axis runs: ``calibration``, ``distance_check``).
    table : the long measurement table (``condition, trial, sample, status, ...``) the
        analysis was computed from; used for figures and nominal values.
    run : the run record and provenance: ``RunRecord.to_dict()`` plus ``"provenance"``
        (``None`` for a table file).
    frames : the per-frame table (``export --frames``) for the single-frame vs frame-mean
        comparison; ``None`` when samples have one frame.
    kind : the protocol kind (``Kind.name``); ``None`` for a table without a protocol.
    kind_title : the kind's report title (``Kind.title``).
    kind_sections : the kind's own sections (``Kind.report_sections``), added after the
        pose sections.
    title : the document title; default: the protocol title.
    source : what was analysed, for the title block when there is no run (a file path).
    map_sheet_mm : (x0, y0, width, height) of the map sheet in the map frame, drawn under
        the poses when given.
    progress : called with a short message at each stage (long reports).

    Returns
    -------
    ReportInfo with the page count, the figure captions and the table titles.

    Sections whose data is absent from ``analysis``/``table`` are left out.
    """
    table_layout = str(analysis.get("kind") or "groups")
    kind_title = kind_title or _TABLE_TITLES.get(table_layout, "Measurement report")
    if table is not None:
        table = normalise_table(table)
    if frames is not None:
        frames = normalise_table(frames)
    doc_title = title or (run or {}).get("title") or kind_title
    reference = (run or {}).get("run_id") or (Path(source).name if source else "")
    doc = ReportDocument(doc_title, reference=f"run {reference}" if run else reference,
                         generator=f"seeprobe {__version__}", progress=progress)
    subtitle = kind_title + (f" — run {run.get('run_id')}" if run else
                             f" — table {source}" if source else "")
    settings = _settings(analysis, table, run, source, kind or f"table ({table_layout})")
    generated = _generated()
    origin, simulated = data_origin(run, analysis,
                                    tuple(table.columns) if table is not None else ())
    doc.progress("title block, conclusion and measurement conditions")
    doc.title_block(doc_title, subtitle)
    _add_identification(doc, identification_rows(run, origin, source, generated))
    warnings = _warnings(analysis, run)
    add_conclusion(doc, analysis, simulated)
    if warnings:
        doc.heading("Warnings of the analysis", level=2)
        doc.bullets(warnings, "warning")
    add_measurement_conditions(doc, run, origin)

    _add_result_sections(doc, analysis, table, frames, kind_sections, map_sheet_mm)
    _add_sign_off(doc)
    add_provenance_appendix(doc, run=run, settings=settings, generated=generated)
    if table is not None and len(table):
        _add_table_appendix(doc, table, _outlier_keys(analysis))
    return doc.save(path)


def _warnings(analysis: dict, run: dict | None) -> list[str]:
    """The analysis' warnings, an unfinished run's first."""
    warnings = [str(w) for w in analysis.get("warnings") or []]
    if run and run.get("status") and run["status"] != "completed":
        warnings.insert(0, f"run {run.get('run_id')} is {run['status']}: "
                        f"{run.get('samples', '?')} of {run.get('planned_samples', '?')} planned "
                        "samples are stored; the results cover those only")
    return warnings


def _settings(analysis: dict, table: pd.DataFrame | None, run: dict | None,
              source: str | None, kind: str) -> dict[str, Any]:
    """The analysis settings and software of the provenance appendix."""
    applied = bool(analysis.get("conditions"))  # outliers and α only where the analysis used them
    return {
        "Study kind": kind,
        "Outlier policy": analysis.get("outlier_policy") if applied else None,
        "Significance level α": analysis.get("alpha") if applied else None,
        "Welch pairs tested": _PAIRS_TEXT.get(str(analysis.get("pairs")))
        if analysis.get("comparisons") else None,
        "Size of the test family (Holm)": analysis.get("family_size") or None,
        "Groups analysed": len(analysis.get("conditions") or {}) or None,
        "Samples in the table": len(table) if table is not None else None,
        "Source table": source if not run else None,
        "Report software": f"seeprobe {__version__}, Python {platform.python_version()}",
        "Report host": platform.node() or None,
    }


def _add_result_sections(doc: ReportDocument, analysis: dict, table: pd.DataFrame | None,
                         frames: pd.DataFrame | None, kind_sections: KindSections | None,
                         map_sheet_mm) -> None:
    """The pose sections of a measurement table, the kind's own, ISO 230-2."""
    if analysis.get("conditions") and table is not None and len(table):
        add_pose_sections(doc, analysis=analysis, table=table, frames=frames,
                          map_sheet_mm=map_sheet_mm)
    if kind_sections is not None:
        kind_sections(doc, analysis, table, doc.progress)
    if isinstance(analysis.get("iso230_2"), dict) and analysis["iso230_2"]:
        doc.progress("ISO 230-2 section")
        add_iso230_section(doc, analysis["iso230_2"], table)
    if not analysis.get("conditions"):
        add_no_budget_note(doc)


_PAIRS_TEXT = {"same-nominal": "same-nominal: pairs of groups commanded to the same nominal pose",
               "all": "all: every pair of groups with the same sample name"}


def _add_identification(doc: ReportDocument, rows: list[list[str]]) -> None:
    doc.key_value_table(["Identification", ""], rows, "What this report is about", 0.24)


def identification_rows(run: dict | None, origin: str, source: str | None,
                        generated: str) -> list[list[str]]:
    """Page 1: what the data is (simulated or real), which run, when."""
    rows = [["Data", origin]]
    if run:
        rows.append(["Run", f"{run.get('run_id')} ({run.get('status', '—')}; "
                            f"{run.get('samples', '—')} of {run.get('planned_samples', '—')} "
                            "planned samples stored)"])
        rows.append(["Protocol", f"{run.get('protocol', '—')}: {run.get('title', '')}"])
        rows.append(["Measured (UTC)", f"{_when(run.get('started'))} to {_when(run.get('ended'))}"])
    elif source:
        rows.append(["Source", str(source)])
    rows.append(["Report generated (UTC)", generated])
    return rows


def _when(stamp: Any) -> str:
    text = str(stamp or "—")
    return text.replace("T", " ")[:19]


def add_no_budget_note(doc: ReportDocument) -> None:
    """Five-axis and ISO 230-2 analyses (no groups, so no GUM budget, which only group
    statistics state): the report says that it states none rather than leaving it out."""
    doc.heading("Uncertainty budget", level=2)
    doc.paragraph("This analysis states no GUM uncertainty budget: its figures (ISO 230-2 "
                  "and ISO 9283 statistics, identified parameters with their standard "
                  "deviations, distance errors) are reported with the spread they carry, "
                  "not with an expanded uncertainty.", "note")


def _outlier_keys(analysis: dict) -> dict[tuple[str, int, str], str]:
    """``(condition, trial, sample)`` → the variables it was flagged on, for the appendix."""
    keys: dict[tuple[str, int, str], str] = {}
    for group, d in (analysis.get("conditions") or {}).items():
        condition = str(d.get("condition") or group.split("/")[0])
        for o in d.get("outliers") or []:
            if not isinstance(o, dict) or o.get("trial") is None:
                continue
            key = (condition, int(o["trial"]), str(o.get("sample") or group.split("/")[-1]))
            var = o.get("variable") or "?"
            keys[key] = f"{keys[key]}, {var}" if key in keys else str(var)
    return keys


def _add_sign_off(doc: ReportDocument) -> None:
    """Lines for the people who measured, evaluated and approved (the report is signed)."""
    doc.heading("Sign-off")
    doc.table(["Role", "Name", "Date", "Signature"],
              [["Measured by", "", "", ""], ["Evaluated by", "", "", ""],
               ["Approved by", "", "", ""]],
              "Responsibility for this report", col_widths=[0.2, 0.35, 0.15, 0.3],
              first_col_bold=True, row_height_mm=9)


def _spread(table: pd.DataFrame, column: str) -> float | None:
    """A column's typical uncertainty: its median ``u_`` column, else the median scatter
    within a condition and sample (never the spread between commanded poses)."""
    u = table.get(f"u_{column}")
    if u is not None and u.notna().any() and float(u.median()) > 0:
        return float(u.median())
    keys = [c for c in ("condition", "sample") if c in table]
    values = table[column]
    s = values.groupby([table[k] for k in keys]).std() if keys else pd.Series([values.std()])
    s = s[s > 0]
    return float(s.median()) if len(s) else None


def appendix_decimals(table: pd.DataFrame, columns: list[str]) -> dict[str, int]:
    """Decimals per column, one number per unit and kind of column: measured values to one
    digit below the 2nd significant digit of their typical uncertainty; uncertainty columns
    (``u_``, ``us_``) to 2 significant digits of their median."""
    wanted: dict[str, int] = {}
    for c in columns:
        v = table[c]
        if c.startswith(("u_", "us_")):
            ref = float(v.abs().median()) if v.notna().any() else None
            extra = 0
        else:
            ref, extra = _spread(table, c), 1
        if ref and ref > 0 and math.isfinite(ref):
            wanted[c] = int(min(max(decimals_for(ref, 2) + extra, 0), 7))
        else:
            wanted[c] = column_decimals(v, 4, 6)

    def group(c: str) -> tuple[bool, str | None]:
        return c.startswith(("u_", "us_")), printed_unit(c)

    by_group: dict[tuple[bool, str | None], int] = {}
    for c, d in wanted.items():
        by_group[group(c)] = max(by_group.get(group(c), 0), d)
    return {c: by_group[group(c)] for c in columns}


def appendix_columns(table: pd.DataFrame) -> tuple[list[str], list[str]]:
    """``(columns listed, columns left out with why)``: measured values, then their
    uncertainties and the simulated truth; the nominal (commanded) values are in the group
    tables."""
    values = value_columns(table)
    extra = [c for c in table.columns if c.startswith(("u_", "us_", "true_"))
             and printed_unit(c) is not None]
    left_out = [c for c in table.columns if c.startswith("nominal_")]
    return values + extra, left_out


def _add_table_appendix(doc: ReportDocument, table: pd.DataFrame,
                        outliers: dict[tuple[str, int, str], str]) -> None:
    """Appendix: the first 400 measured samples themselves, every value column (split into
    tables of 6 columns beside the keys, never silently dropped), for audit; outliers are
    marked in the status column."""
    limit = 400
    table = table.copy()
    keys = [c for c in ("condition", "trial", "sample", "status", "axis", "direction", "cycle")
            if c in table]
    iso = {"target_mm", "actual_mm"} <= set(table.columns)
    left_out: list[str] = []
    if iso:  # ISO 230-2: show x_ij itself
        table["deviation_um"] = (table["actual_mm"] - table["target_mm"]) * 1e3
        values = ["target_mm", "actual_mm", "deviation_um"]
        decimals = {"target_mm": 6, "actual_mm": 6,
                    "deviation_um": column_decimals(table["deviation_um"], 4)}
    else:
        values, left_out = appendix_columns(table)
        decimals = appendix_decimals(table, values)
    doc.heading("Appendix B: measured samples")
    if len(table) > limit:
        doc.paragraph(f"The table has {len(table)} rows; the first {limit} are listed. The full "
                      "table is available with 'seeprobe export'.", "note", intro=True)
    def key_cell(d: dict, c: str) -> str:
        text = str(d.get(c, ""))
        if c == "status" and outliers:
            flagged = outliers.get((str(d.get("condition")), d.get("trial"), str(d.get("sample"))))
            if flagged:
                text += f" (outlier: {flagged}, not used)"
        return text

    records = table.head(limit).to_dict("records")
    chunks = [values[i:i + 6] for i in range(0, len(values), 6)] or [[]]
    for i, shown in enumerate(chunks):
        # a row with none of this part's values (a five-axis pose row in the axis columns)
        # is left out of that part and counted; failed samples stay in the first part
        listed = [d for d in records if any(is_finite_number(d.get(c)) for c in shown)
                  or (i == 0 and str(d.get("status")) == "failed") or not shown]
        rows = [[key_cell(d, c) for c in keys] + [format_fixed(d.get(c), decimals[c])
                                                  for c in shown] for d in listed]
        part = f" (part {i + 1} of {len(chunks)}: {', '.join(shown)})" if len(chunks) > 1 else ""
        notes = []
        if len(listed) < len(records):
            notes.append(f"{len(records) - len(listed)} rows have none of these columns' "
                         "values and are not repeated here.")
        if i == len(chunks) - 1 and left_out:
            notes.append(f"Not listed: {', '.join(left_out)} (the commanded values, constant "
                         "per condition: see the Nominal rows of the group tables).")
        if i == len(chunks) - 1 and "reason" in table and table["reason"].notna().any():
            notes.append("Reasons of failed samples: see the table of failed measurements, "
                         "or 'seeprobe export'.")
        doc.table([c.capitalize() for c in keys] + [humanize_key(c) for c in shown], rows,
                  ("Measured samples (frame means); failed samples have no values" if not iso
                   else "Measured approaches: target, actual position and deviation "
                   "x_ij = P_ij − P_i") + part, notes=notes or None)


def normalise_table(table: pd.DataFrame) -> pd.DataFrame:
    """Numbers as numbers (a CSV read as text): trials, cycles, frames, unit columns; the
    sections read the tables normalised."""
    table = table.copy()
    for c in table.columns:
        if c in ("trial", "cycle", "frame") or printed_unit(c) is not None:
            converted = pd.to_numeric(table[c], errors="coerce")
            if c in ("trial", "cycle", "frame") and converted.notna().all():
                converted = converted.astype(int)
            table[c] = converted
    return table


def build_reproduction_report(path: str | Path, *, study: str, rows: Sequence[dict[str, Any]],
                              figures: Sequence[tuple[plt.Figure, str]] = (),
                              provenance: dict[str, Any] | None = None, title: str | None = None,
                              summary: str | None = None,
                              sections: Sequence[tuple[str, Sequence[dict[str, Any]]]] = (),
                              notes: Sequence[str] = (), data_origin: str | None = None,
                              progress: Progress | None = None) -> ReportInfo:
    """Write the PDF of a reproduced study: published against re-derived values.

    Parameters
    ----------
    path : the PDF to write (atomically).
    study : the study's name (``"see-nxt"``, ``"five-axis"``).
    rows : one dict per compared quantity; keys become columns in first-seen order, keys
        with a unit suffix get the unit in their header (``published_mm`` → ``published (mm)``).
        Typical: ``quantity, unit, published, derived, difference, tolerance, ok``.
    figures : ``(matplotlib Figure, caption)`` pairs; numbered "Figure N: caption".
    provenance : data files, hashes, versions ... (a key-value table).
    title, summary : the document title and an opening paragraph.
    sections : further ``(heading, rows)`` tables, laid out like ``rows``.
    notes : paragraphs after the tables (method notes, the seed's defects avoided).
    data_origin : what the re-derived values come from (real published data, a simulated
        rig), stated on page 1.
    """
    doc_title = title or f"Reproduction of the study {study}"
    doc = ReportDocument(doc_title, reference=study, generator=f"seeprobe {__version__}",
                         progress=progress)
    doc.title_block(doc_title, f"seeprobe reproduce {study} — generated {_generated()} UTC")
    _add_identification(doc, [["Data", data_origin or "not stated by the caller"],
                              ["Study", study]])
    if summary:
        doc.paragraph(summary)
    prov, _ = provenance_rows(None, provenance or {})
    if prov:
        doc.key_value_table(["Provenance field", "Value"], prov,
                            "Provenance of the reproduction", 0.33)
    doc.progress("comparison tables")
    all_sections = [("Published against re-derived values", rows), *sections]
    for heading, body in all_sections:
        if not body:
            continue
        doc.heading(heading)
        keys = list(dict.fromkeys(k for r in body for k in r))
        doc.table([humanize_key(k) for k in keys],
                  [[format_number(r.get(k), 5) for k in keys] for r in body], cited_title(heading))
    if figures:
        doc.heading("Figures")
        for fig, caption in figures:
            doc.figure(fig, caption)
    for n in notes:
        doc.paragraph(n, "note")
    return doc.save(path)


_CITED = re.compile(r"^(Table|Tab\.|Figure|Fig\.|Eq\.|Equation)\s*(\d+)", re.IGNORECASE)


def cited_title(title: str) -> str:
    """A table title that names the study's own table ("Table 2: accuracy") would read
    "Table 3: Table 2: accuracy" once numbered; it names it as the study's instead.

    Examples
    --------
    >>> cited_title("Table 2: accuracy")
    "the study's Table 2: accuracy"
    >>> cited_title("Accuracy")
    'Accuracy'
    """
    return _CITED.sub(lambda m: f"the study's {m.group(1)} {m.group(2)}", title, count=1)


