"""Sections of five-axis calibration, single-axis distance checks and ISO 230-2 axes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from seeprobe.report import figures
from seeprobe.report.document import ReportDocument
from seeprobe.report.formatting import (
    column_decimals,
    dig,
    format_fixed,
    format_measurement,
    format_number,
    format_uncertainty,
    format_value,
    humanize_key,
    is_finite_number,
    label,
    split_unit,
    symbol,
)

#: The validation's error quantities and how a report names them.
_VALIDATION_QUANTITIES = (("position_error_um", "position error ΔT (µm)"),
                          ("orientation_error_deg", "orientation error ΔR (°)"))
_WHEN = ("before", "after")


def parameter_unit(param: dict) -> tuple[str, str]:
    """``(display name, unit)`` of an identified parameter (``E_B0A_deg`` → ``E_B0A``, °);
    a name without a unit suffix is dimensionless (distortion coefficients)."""
    stem, unit = split_unit(str(param.get("name", "")))
    return stem, unit or "1"


def per_pose_errors(validation: dict, quantity: str) -> tuple[list, list] | None:
    """Before/after per-pose errors of ``quantity`` if the document carries them: the
    validation's ``per_pose.position_before_um`` (kinematics' layout), else
    ``validation[quantity]["before"]["values"]``."""
    stem, unit = quantity.rsplit("_error_", 1)
    per_pose = validation.get("per_pose") or {}
    node = validation.get(quantity) or {}
    before = per_pose.get(f"{stem}_before_{unit}") or (node.get("before") or {}).get("values")
    after = per_pose.get(f"{stem}_after_{unit}") or (node.get("after") or {}).get("values")
    return (before, after) if before and after else None


def add_calibration_section(doc: ReportDocument, calibration: dict) -> None:
    """Identified parameters, identifiability, validation along the circle, paper summary."""
    doc.heading("Five-axis geometric calibration")
    _parameter_tables(doc, calibration.get("parameters") or [])
    _identification_table(doc, calibration)
    _validation_parts(doc, calibration.get("validation") or {})
    add_truth_parts(doc, calibration)


def _parameter_tables(doc: ReportDocument, params: list[dict]) -> None:
    """One table of identified parameters per unit (with the simulated truth when known)."""
    by_unit: dict[str, list[dict]] = {}
    for p in params:
        by_unit.setdefault(parameter_unit(p)[1], []).append(p)
    has_true = any(is_finite_number(p.get("true")) for p in params)
    for unit, group in by_unit.items():
        rows = []
        for p in group:
            name, _ = parameter_unit(p)
            std = p.get("std") if is_finite_number(p.get("std")) and p.get("std") else None
            identified = p.get("identified")

            def cell(value: Any, std: float | None = std) -> str:  # to the digits of std
                return format_value(value, std) if std else format_number(value, 5)

            row = [name, cell(p.get("nominal")),
                   format_measurement(identified, std) if std else cell(identified)]
            if has_true:
                row.append(cell(p.get("true")))
                z = ((identified - p["true"]) / std
                     if std and is_finite_number(identified) and is_finite_number(p.get("true"))
                     else None)
                row.append(format_number(z, 2))
            row.append(str(p.get("status", "—")))
            rows.append(row)
        header = ["Parameter", f"Nominal ({unit})", f"Identified ± std ({unit})"]
        widths = [0.18, 0.17, 0.25]
        if has_true:
            header += [f"True, simulated ({unit})", "(identified − true)/std (1)"]
            widths += [0.17, 0.12]
        header.append("Status")
        widths.append(0.11)
        kind = {"mm": "lengths", "µm": "lengths", "°": "angles", "1": "dimensionless"}.get(
            unit, unit)
        notes = [f"{parameter_unit(p)[0]}: {p.get('status')} — {p.get('merged_into') or p.get('note')}"
                 for p in group if p.get("merged_into") or p.get("note")]
        doc.table(header, rows, f"Geometric parameters: {kind} ({unit}); fixed and merged "
                  "parameters cannot be separated from the mounts and keep their nominal value",
                  col_widths=widths, first_col_bold=True, notes=notes)


def _identification_table(doc: ReportDocument, calibration: dict) -> None:
    """Method, convergence and identifiability of the fit."""
    source = {**(calibration.get("identification") or {}), **calibration}
    ident = [(humanize_key(k), source[k]) for k in (
        "method", "iterations", "converged", "n_poses", "n_parameters", "rank",
        "condition_number", "observability_o1", "sigma0_squared")
        if k in source and not isinstance(source[k], (dict, list))]
    ident += [(f"{key.replace('_', ' ')} {label(sub)}", v)
              for key in ("residual_rms_before", "residual_rms_after")
              for sub, v in (source.get(key) or {}).items()]
    ident += [(f"simulated truth: {humanize_key(k)}", v)
              for k, v in (calibration.get("coverage") or {}).items()]
    if ident:
        rows = [[k, v if isinstance(v, str) else format_number(v, 4)] for k, v in ident]
        doc.key_value_table(["Identification quantity (unit)", "Value"], rows,
                            "Identification: method, convergence and identifiability of the "
                            "scaled identification Jacobian (rank, condition number, "
                            "observability index O1)", 0.5)


def _validation_parts(doc: ReportDocument, validation: dict) -> None:
    """Errors along the validation circle before and after, beside the paper's
    (``validation.paper`` of the document)."""
    for quantity, ylabel in _VALIDATION_QUANTITIES:
        series = per_pose_errors(validation, quantity)
        paper = tuple(dig(validation, "paper", quantity, when, "mean") for when in _WHEN)
        if series:
            doc.figure(figures.before_after_plot(
                *series, ylabel=ylabel, paper=paper if all(map(is_finite_number, paper)) else None),
                       f"{ylabel[0].upper()}{ylabel[1:]} at the {len(series[0])} validation "
                       "poses of the circle before (nominal Φ) and after calibration (identified "
                       "Φ), same images; dashed: means, dotted: the paper's means "
                       f"({'Fig. 12' if quantity.startswith('position') else 'Fig. 13'}).")
    rows = validation_summary_rows(validation)
    if rows:
        doc.table(["Quantity (unit)", "Before: this run", "Before: paper", "After: this run",
                   "After: paper"], rows,
                  "Validation on the circle against the paper (seed 000, Figs. 12–13), "
                  "camera-relative: the model against the same camera's measurements "
                  "(Eq. 21–22)", col_widths=[0.32, 0.17, 0.17, 0.17, 0.17],
                  first_col_bold=True)


def truth_rows(calibration: dict) -> list[list[str]]:
    """Per method: camera-relative after, against the truth with the placement removed, and
    the camera placement itself (simulated runs)."""
    parts = [(calibration.get("method", "two-step"), calibration)]
    if isinstance(calibration.get("two_step"), dict):
        parts.append(("two-step", calibration["two_step"]))
    rows = []
    for method, part in parts:
        if part.get("validation_true"):
            rows.append([method, *[format_number(dig(part, "validation", q, "after", "mean"), 4)
                                   for q, _ in _VALIDATION_QUANTITIES],
                         *[format_number(dig(part, "validation_true", q, "mean"), 4)
                           for q, _ in _VALIDATION_QUANTITIES],
                         *[format_number(dig(part, "camera_placement", k), 3)
                           for k in ("rotation_mrad", "offset_um")]])
    return rows


def add_truth_parts(doc: ReportDocument, calibration: dict) -> None:
    """The simulated conditions and the errors against the simulated truth, in two parts."""
    cond = calibration.get("simulated_conditions")
    if isinstance(cond, dict):
        doc.paragraph("Simulated conditions (a simulation, not a real platform): " + "; ".join(
            f"{humanize_key(k)}: {_short(v)}" for k, v in cond.items()) + ".")
    rows = truth_rows(calibration)
    if rows:
        doc.table(["Method", "Camera-relative ΔT (µm)", "Camera-relative ΔR (°)",
                   "True ΔT, placement removed (µm)", "True ΔR, placement removed (°)",
                   "Camera placement (mrad)", "Camera placement (µm)"], rows,
                  "After calibration, mean over the validation poses, judged in two parts: "
                  "against the simulated truth once the camera frame's unobservable placement "
                  "(the best constant rigid transform on the camera side) is removed, and that "
                  "placement itself; camera-relative as in the paper for comparison",
                  col_widths=[0.16, 0.14, 0.14, 0.15, 0.15, 0.13, 0.13], first_col_bold=True)


def _short(v: Any) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k} {_short(x)}" for k, x in v.items())
    if isinstance(v, float):
        return format_number(v, 3)
    return str(v)


def validation_summary_rows(validation: dict) -> list[list[str]]:
    """This run's validation figures beside the paper's (``validation.paper`` of the
    document; "—" where it has none)."""
    rows = []
    for quantity, label_text in _VALIDATION_QUANTITIES:
        for stat in ("mean", "max"):
            if all(dig(validation, quantity, when, stat) is None for when in _WHEN):
                continue
            rows.append([f"{stat} {label_text}",
                         *[format_number(dig(doc, quantity, when, stat), 4)
                           for when in _WHEN for doc in (validation, validation.get("paper"))]])
    red = validation.get("reduction_pct") or {}
    for key, text in (("position", "reduction of the mean position error (%)"),
                      ("orientation", "reduction of the mean orientation error (%)")):
        if key in red:
            rows.append([text, "", "", format_number(red[key], 4),
                         format_number(dig(validation, "paper", "reduction_pct", key), 4)])
    return rows


def add_distance_check_section(doc: ReportDocument, check: dict) -> None:
    """d_e per step per axis (the paper's Fig. 6) and its summary."""
    doc.heading("Single-axis distance checks")
    if check:
        bounds = {v.get("paper_bound_um") for v in check.values()} - {None}
        doc.figure(figures.distance_check_plot({axis: v["d_e_um"] for axis, v in check.items()},
                                               bound_um=min(bounds, default=None)),
                   "Distance error d_e = d_m − d_a per 1 mm step (d_a from the encoders, d_m "
                   "from vision) for each axis; dotted: the paper's ±5 µm for X and Y (Fig. 6).")
    rows = []
    for axis, v in check.items():
        d_e = [x for x in v.get("d_e_um") or [] if is_finite_number(x)]
        s = float(np.std(d_e, ddof=1)) if len(d_e) > 1 else None
        rows.append([f"{axis}", format_number(len(d_e)),
                     format_number(v.get("mean_abs_um"), 3), format_number(v.get("max_abs_um"), 3),
                     format_uncertainty(s),
                     "≤ 5 µm" if axis.upper() in ("X", "Y") else "rises away from focus"])
    if rows:
        doc.table(["Axis", "Steps", "mean |d_e| (µm)", "max |d_e| (µm)", "s of d_e (µm)",
                   "Paper (µm)"], rows,
                  "Single-axis 1 mm distance checks: d_e = d_m − d_a", first_col_bold=True,
                  col_widths=[0.1, 0.1, 0.18, 0.18, 0.18, 0.26])


_ISO230_KEYS = (
    ("B_mm", "reversal value B = max |B_i|"),
    ("B_mean_mm", "mean reversal value B̄"),
    ("R_up_mm", "unidirectional repeatability R↑"),
    ("R_down_mm", "unidirectional repeatability R↓"),
    ("R_mm", "bidirectional repeatability R"),
    ("E_up_mm", "unidirectional systematic positioning error E↑"),
    ("E_down_mm", "unidirectional systematic positioning error E↓"),
    ("E_mm", "bidirectional systematic positioning error E"),
    ("M_mm", "range of mean bidirectional positioning error M"),
    ("A_up_mm", "unidirectional accuracy A↑"),
    ("A_down_mm", "unidirectional accuracy A↓"),
    ("A_mm", "bidirectional accuracy of positioning A"),
)

_TARGET_KEYS = ("target_mm", "n_up", "n_down", "mean_up_mm", "mean_down_mm", "mean_mm", "B_mm",
                "s_up_mm", "s_down_mm", "R_up_mm", "R_down_mm", "R_mm")


def iso230_axes(iso: dict) -> dict[str | None, dict]:
    """``{axis: figures}``; a single axis (no axis column) is keyed ``None``."""
    if any(k in iso for k, _ in _ISO230_KEYS):
        return {None: iso}
    return {k: v for k, v in iso.items() if isinstance(v, dict)}


def add_iso230_section(doc: ReportDocument, iso: dict, table: pd.DataFrame | None) -> None:
    """ISO 230-2 axis figures, per-target table (µm) and the deviation plot of linear axes
    (figures in mm); axes in other units (a rotary axis in arcsec) are their kind's to lay
    out."""
    linear = {axis: res for axis, res in iso230_axes(iso).items() if "A_mm" in res}
    if not linear:
        return
    doc.heading("ISO 230-2: accuracy and repeatability of positioning")
    for axis, res in linear.items():
        name = ("the axis" if not axis else str(axis) if "axis" in str(axis).lower()
                else f"axis {axis}")
        rows = [[text, symbol_key(key), format_number(res[key] * 1e3, 4)]
                for key, text in _ISO230_KEYS if is_finite_number(res.get(key))]
        if rows:
            doc.table(["Quantity (ISO 230-2)", "Symbol", "Value (µm)"], rows,
                      f"ISO 230-2 figures of {name}", col_widths=[0.55, 0.15, 0.3],
                      first_col_bold=True)
        targets = res.get("targets") or []
        if targets:
            keys = [k for k in _TARGET_KEYS if any(k in t for t in targets)]
            header = [humanize_key(k).replace("(mm)", "(µm)") if k != "target_mm"
                      else "target P_i (mm)" for k in keys]
            scale = {k: (1.0 if k == "target_mm" else 1e3) for k in keys if k.endswith("_mm")}
            decimals = {k: column_decimals([t.get(k) * scale[k] for t in targets
                                            if is_finite_number(t.get(k))], 3 if k != "target_mm"
                                           else 6) for k in scale}
            body = [[format_fixed(t[k] * scale[k] if is_finite_number(t.get(k)) else None,
                                  decimals[k]) if k in scale else format_number(t.get(k))
                     for k in keys] for t in targets]
            doc.table(header, body, f"ISO 230-2 per target position of {name}: mean "
                      "unidirectional deviations x̄↑, x̄↓, reversal B_i, s_i, repeatability R_i")
        for w in res.get("warnings") or []:
            doc.paragraph(f"Warning: {w}", "warning")
        if targets and all(is_finite_number(t.get("target_mm")) for t in targets):
            points = approach_points(table, axis)
            doc.figure(figures.iso230_deviation_plot(targets, points=points, axis=axis),
                       f"ISO 230-2 positioning deviations of {name}: mean unidirectional "
                       "deviations x̄↑ (▲) and x̄↓ (▼) at each target with x̄ ± 2s (dashed)"
                       + ("; dots: every approach." if points is not None else "."))


def approach_points(table: pd.DataFrame | None, axis: str | None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Every approach as ``(target_mm, direction "up"/"down", deviation_um)``: from an ISO
    230-2 table (``target_mm, direction, actual_mm``), or from a five-axis run's rows of
    the axis (sample ``tNN+``/``tNN-``, ``position_mm``, ``deviation_um``); the table
    normalised (``build.normalise_table``: unit columns are numbers)."""
    if table is None:
        return None
    if {"target_mm", "direction", "actual_mm"} <= set(table.columns):
        t = table if axis is None or "axis" not in table else table[
            table["axis"].astype(str) == str(axis)]
        target, actual = t["target_mm"].to_numpy(dtype=float), t["actual_mm"].to_numpy(dtype=float)
        direction = t["direction"].astype(str).str.lower().replace(
            {"+": "up", "-": "down"}).to_numpy()
        return target, direction, (actual - target) * 1e3
    if {"position_mm", "deviation_um", "condition", "sample"} <= set(table.columns):
        t = table[table["condition"].astype(str) == str(axis)] if axis else table
        dev, pos = t["deviation_um"].to_numpy(dtype=float), t["position_mm"].to_numpy(dtype=float)
        sign = t["sample"].astype(str).str[-1].to_numpy()
        keep = np.isfinite(dev) & np.isfinite(pos) & np.isin(sign, ["+", "-"])
        if keep.any():
            direction = np.where(sign[keep] == "+", "up", "down")
            return pos[keep] - dev[keep] * 1e-3, direction, dev[keep]
    return None


def symbol_key(key: str) -> str:
    return symbol(split_unit(key)[0].replace("B_mean", "B̄"))
