"""What the data is and under which conditions it was measured; the report's conclusion.

Page 1 of a report says whether its data come from a simulated rig (and synthetic camera)
or from real hardware, states the conclusion (conformity with the protocol's acceptance
limits where it declares them, else what was measured and how well), and lists the
measurement conditions: camera calibration, target or map, environment, operator.
"""

from __future__ import annotations

import math
from typing import Any

from seeprobe.conventions import Devices, Provenance
from seeprobe.conventions.provenance import InputFile
from seeprobe.report.document import ReportDocument
from seeprobe.report.fiveaxis import iso230_axes
from seeprobe.report.formatting import (
    dig,
    format_measurement,
    format_number,
    format_uncertainty,
    format_value,
    is_finite_number,
    label,
    split_unit,
)

#: What each measurement mode means for the data.
MEASUREMENT_MODES = {
    "ideal": "ideal: the simulated true pose plus Gaussian noise (no images)",
    "corners": "corners: projected target corners with pixel noise, measured by the pose "
               "solver (no rendered images)",
    "camera": "camera: every frame rendered by the synthetic camera (or captured) and "
              "measured by the vision pipeline",
}
_SIMULATED_CAMERAS = ("synthetic",)


def run_provenance(run: dict | None) -> Provenance:
    """The :class:`Provenance` of a report's run (empty without a stored run)."""
    return (run or {}).get("provenance") or Provenance()


def _devices(run: dict | None) -> Devices:
    return run_provenance(run).devices or Devices()


def data_origin(run: dict | None, analysis: dict, table_columns: tuple[str, ...] = ()
                ) -> tuple[str, bool | None]:
    """``(text, simulated)``: what the data is, for the title block.

    ``simulated`` is ``True`` for a simulated rig, ``False`` for hardware or published
    real data, ``None`` when nothing says (a table file without ``true_`` columns).
    """
    if not run:
        if nxt_data := dig(analysis, "source", "nxt_data"):
            return f"real measurements: the NXT study's published marker files ({nxt_data})", False
        if any(c.startswith("true_") for c in table_columns):
            return ("simulated: the table carries true_ columns (ground truth of a "
                    "simulated rig)"), True
        return ("origin not recorded: a table file, neither a stored simulated run nor a "
                "stored hardware run"), None
    prov = run_provenance(run)
    devices = _devices(run)
    device = devices.device or {}
    camera = devices.camera or {}
    sensor = devices.sensor or {}
    driver = str(device.get("driver") or "simulated")
    camera_driver = str(camera.get("driver") or "synthetic")
    mode = str(prov.measurement or sensor.get("sensor") or "")
    if driver == "simulated":
        model = f" ({device['model']})" if device.get("model") else ""
        cam = ("synthetic camera" if camera_driver in _SIMULATED_CAMERAS
               else f"camera {camera_driver}")
        what = {"ideal": "no images: true pose plus noise",
                "corners": "no images: projected corners with pixel noise",
                "camera": "rendered images"}.get(mode, mode)
        return f"simulated rig{model} / {cam} ({what})", True
    build = dig(device, "build_info", "VER")
    ident = ", ".join([f"{k} {device[k]}" for k in ("model", "firmware", "version", "serial",
                                                    "port") if device.get(k)]
                      + ([f"build {build}"] if build else []))
    cam_ident = ", ".join(f"{k} {camera[k]}" for k in ("source", "name", "serial")
                          if camera.get(k) not in (None, ""))
    real = f"real device: {driver}{f' ({ident})' if ident else ''}"
    if camera_driver in _SIMULATED_CAMERAS or mode in ("ideal", "corners"):
        return (f"{real} / synthetic camera ({mode or 'simulated'}): the measurements are "
                "simulated at the positions the controller reported"), True
    return (f"{real} / camera {camera_driver}{f' ({cam_ident})' if cam_ident else ''}"), False


# -- measurement conditions ---------------------------------------------------------------

def _file_rows(what: str, facts: InputFile) -> list[list[str]]:
    """Rows describing one input file as the run recorded it (path, hash, its own header)."""
    if facts.error:
        return [[what, f"{facts.path}: could not be read when the run started "
                       f"({facts.error})"]]
    what = what[0].upper() + what[1:]
    rows = [[what, facts.path], [f"{what}: SHA-256", facts.sha256 or "—"]]
    if facts.header:
        rows.append([f"{what}: header comment (who or what made it)", facts.header])
    rows.append([f"{what}: date", f"{facts.date} (declared)" if facts.date
                 else f"{facts.modified or '—'} (file modified; no date declared)"])
    if facts.declared.get("rms_px") is not None:
        rows.append([f"{what}: reprojection RMS",
                     f"{format_number(facts.declared['rms_px'], 3)} px"])
    declared = facts.tolerances
    if declared:
        rows.append([f"{what}: declared tolerances",
                     "; ".join(f"{k} = {format_number(v, 4) if isinstance(v, float) else v}"
                               for k, v in declared.items())])
    elif what != "Camera calibration":
        rows.append([f"{what}: declared tolerances", "none declared in the file: its geometry "
                     "is taken as exact (no type B term for it)"])
    return rows


def condition_rows(run: dict | None) -> list[list[str]]:
    """The measurement conditions as ``[condition, value]`` rows."""
    rows: list[list[str]] = []
    prov = run_provenance(run)
    declared = (run or {}).get("protocol_doc") or {}
    devices = _devices(run)
    camera = devices.camera or {}
    sensor = devices.sensor or {}
    inputs = prov.inputs
    mode = prov.measurement
    if mode:
        rows.append(["Measurement mode", MEASUREMENT_MODES.get(str(mode), str(mode))])
    if declared.get("frames"):
        rows.append(["Frames per sample", str(declared["frames"])])
    # the camera and its calibration
    if camera:
        parts = [f"driver {camera.get('driver', '—')}"]
        if camera.get("image_size"):
            parts.append("image {}×{} px".format(*camera["image_size"]))
        if camera.get("focal_px"):
            parts.append(f"focal length {format_number(camera['focal_px'], 5)} px")
        if camera.get("source") not in (None, ""):
            parts.append(f"source {camera['source']}")
        rows.append(["Camera", ", ".join(parts)])
    elif isinstance(sensor.get("camera"), dict):
        K = sensor["camera"].get("camera_matrix") or [[None]]  # noqa: N806
        size = sensor["camera"].get("image_size")
        rows.append(["Camera", f"the platform's camera: {size[0]}×{size[1]} px, "
                     f"f = {format_number(K[0][0], 5)} px" if size else "the platform's camera"])
    for key, value in camera.items():  # a calibration the camera driver read back
        if "rms" in str(key).lower() and is_finite_number(value):
            rows.append([f"Camera calibration RMS ({key})", format_number(value, 3)])
    if "camera calibration" in inputs:
        rows += _file_rows("camera calibration", inputs["camera calibration"])
    elif run and (camera.get("driver", "synthetic") == "synthetic" or sensor):
        rows.append(["Camera calibration", "no calibration file: the simulated camera's "
                     "intrinsics are known exactly and used as such (no calibration "
                     "uncertainty enters the results)"])
    elif run:
        rows.append(["Camera calibration", "not recorded by the run"])
    # the target or map
    if "ArUco map" in inputs:
        rows += _file_rows("ArUco map", inputs["ArUco map"])
    if sensor.get("board"):
        rows.append(["Target", f"{sensor['board']} (board spec: inner corners, pitch in mm)"])
    if "platform description" in inputs:
        rows += _file_rows("platform description", inputs["platform description"])
    if sensor:
        noise = ", ".join(f"{k} = {format_number(v, 3)}" for k, v in sensor.items()
                          if is_finite_number(v))
        if noise:
            rows.append(["Simulated sensor noise", noise])
    # environment and operator
    env = declared.get("environment") or {}
    if env:
        parts = []
        if env.get("temperature_C") is not None:
            parts.append(f"temperature {format_number(float(env['temperature_C']), 3)} °C")
        if env.get("humidity_pct") is not None:
            parts.append(f"relative humidity {format_number(float(env['humidity_pct']), 3)} %")
        if env.get("notes"):
            parts.append(str(env["notes"]))
        rows.append(["Environment (declared)", "; ".join(parts) or "declared empty"])
    elif run:
        rows.append(["Environment", "not declared (the protocol has no environment: block)"])
    operator = declared.get("operator")
    started_by = f"started by user {prov.user or 'unknown'} on host {prov.host or 'unknown'}"
    if operator:
        rows.append(["Operator", f"{operator} (declared); run {started_by}"])
    elif run:
        rows.append(["Operator", f"not declared (operator:); run {started_by}"])
    return rows


def add_measurement_conditions(doc: ReportDocument, run: dict | None, origin: str) -> None:
    """The measurement-conditions section: data origin, camera and its calibration,
    target or map with their tolerances, environment and operator."""
    rows = [["Data", origin], *condition_rows(run)]
    if not run:
        rows.append(["Conditions", "a table file records none: camera, calibration, "
                     "environment and operator are unknown to this report"])
    doc.heading("Measurement conditions")
    doc.key_value_table(["Condition", "Value"], rows, "Measurement conditions (as recorded "
                        "when the run started; file hashes identify the exact files used)", 0.28)


# -- conclusion ---------------------------------------------------------------------------

def _declared_number(v: Any) -> str:
    """A declared limit as the protocol wrote it (``0.05``, not ``0.05000``)."""
    return f"{float(v):g}".replace("-", "\u2212")


def _limit_text(r: dict, unit: str | None) -> str:
    u = f" {unit}" if unit else ""
    lo, hi = r.get("min"), r.get("max")
    if lo is not None and hi is not None:
        return f"{_declared_number(lo)} … {_declared_number(hi)}{u}"
    return (f"≤ {_declared_number(hi)}{u}" if hi is not None else f"≥ {_declared_number(lo)}{u}")


def conformity_rows(conformity: dict) -> list[list[str]]:
    """One row per limit: group, statistic, value, U, limit, rule, result."""
    rows = []
    for r in conformity.get("limits") or []:
        stat = str(r.get("statistic", ""))
        unit = split_unit(stat.split(".")[-1])[1]
        value, U = r.get("value"), r.get("U")  # noqa: N806
        rule = str(r.get("rule"))
        if r.get("declared_rule") and r["declared_rule"] != rule:
            rule = f"{rule} (declared {r['declared_rule']}: no U)"
        rows.append([str(r.get("scope")), stat,
                     format_value(value, U) if is_finite_number(U) else format_number(value, 4),
                     format_uncertainty(U) if is_finite_number(U) else "—",
                     _limit_text(r, unit), rule, str(r.get("result", "—")).upper()])
    return rows


def _verdict_sentence(conformity: dict) -> str:
    counts = conformity.get("counts") or {}
    total = sum(counts.values())
    verdict = conformity.get("verdict", "not evaluated")
    parts = [f"{counts.get(k, 0)} {k}" for k in ("pass", "conditional", "fail", "not evaluated")
             if counts.get(k)]
    missing = conformity.get("not_found") or []
    text = (f"Verdict: {verdict.upper()}. {total} limit check(s) against the protocol's "
            f"acceptance limits: {', '.join(parts) or 'none'}.")
    if missing:
        text += (" Not evaluated (no such statistic in the analysis): "
                 + ", ".join(f"acceptance.{m}" for m in missing) + ".")
    return text


def _group_summary(name: str, d: dict) -> str:
    mean, unc = d.get("mean") or {}, d.get("uncertainty") or {}
    parts = []
    for col, m in mean.items():
        parts.append(f"{label(col, unit=False)} = {format_measurement(m, dig(unc, col, 'U'))}"
                     f" {split_unit(col)[1] or ''}".rstrip())
    iso = d.get("iso9283") or {}
    for key in ("AP_P", "RP_l"):
        k = next((k for k in iso if k.startswith(f"{key}_")), None)
        if k and is_finite_number(iso[k]):
            parts.append(f"ISO 9283 {key} = {format_number(iso[k], 3)} {split_unit(k)[1]}")
    used = d.get("n_used", d.get("n"))
    return f"{name} (n = {used} used of {d.get('n', '—')}): " + "; ".join(parts)


def summary_statements(analysis: dict) -> list[str]:
    """What was measured and how well, one statement per group, axis or validation."""
    out = [_group_summary(n, d) for n, d in (analysis.get("conditions") or {}).items()
           if isinstance(d, dict)]
    validation = dig(analysis, "calibration", "validation")
    for q, text, unit in (("position_error_um", "mean position error", "µm"),
                          ("orientation_error_deg", "mean orientation error", "°")):
        b, a = dig(validation, q, "before", "mean"), dig(validation, q, "after", "mean")
        if is_finite_number(b) and is_finite_number(a):
            out.append(f"Validation circle: {text} {format_number(b, 4)} {unit} before, "
                       f"{format_number(a, 4)} {unit} after calibration")
    for axis, v in (analysis.get("distance_check") or {}).items():
        if isinstance(v, dict) and is_finite_number(v.get("max_abs_um")):
            out.append(f"Distance check {axis}: max |d_e| = {format_number(v['max_abs_um'], 3)}"
                       f" µm, mean |d_e| = {format_number(v.get('mean_abs_um'), 3)} µm")
    for axis, f in iso230_axes(analysis.get("iso230_2") or {}).items():
        if is_finite_number(f.get("A_mm")):
            out.append(f"ISO 230-2 {axis or 'the axis'}: accuracy A = "
                       f"{format_number(f['A_mm'] * 1e3, 3)} µm,"
                       f" repeatability R = {format_number((f.get('R_mm') or math.nan) * 1e3, 3)}"
                       f" µm, reversal B = {format_number((f.get('B_mm') or math.nan) * 1e3, 3)}"
                       " µm")
    poses = analysis.get("iso9283") if not analysis.get("conditions") else None
    if isinstance(poses, dict) and poses:
        rp = [(p, v[k]) for p, v in poses.items() if isinstance(v, dict)
              for k in v if k.startswith("RP_l_") and is_finite_number(v[k])]
        unit = next((split_unit(k)[1] for v in poses.values() if isinstance(v, dict)
                     for k in v if k.startswith("RP_l_")), "")
        if rp:
            lo, hi = min(rp, key=lambda t: t[1]), max(rp, key=lambda t: t[1])
            out.append(f"ISO 9283 poses: RP_l from {format_number(lo[1], 3)} {unit} ({lo[0]}) to "
                       f"{format_number(hi[1], 3)} {unit} ({hi[0]}) over {len(rp)} poses")
    return out


def add_conclusion(doc: ReportDocument, analysis: dict, simulated: bool | None) -> None:
    """The conclusion: conformity with the declared limits, else what was measured."""
    doc.heading("Conclusion")
    conformity = analysis.get("conformity")
    if simulated:
        doc.paragraph("The data are simulated: the figures below characterise a simulated "
                      "rig or sensor and its error model, not a physical measurement.",
                      "warning")
    if conformity:
        doc.paragraph(_verdict_sentence(conformity))
        rows = conformity_rows(conformity)
        if rows:
            doc.table(["Group / axis", "Statistic", "Value", "U (95 %)", "Limit", "Decision rule",
                       "Result"], rows,
                      "Conformity with the protocol's acceptance limits",
                      first_col_bold=True,
                      notes=["Decision rules (ILAC-G8:2019): simple — pass iff the value lies "
                             "within the limit; guarded — the expanded uncertainty U is the "
                             "guard band: pass iff the value lies at least U inside the limit, "
                             "fail iff more than U outside, else CONDITIONAL (inside the guard "
                             "band: conformity neither shown nor refuted). A statistic without "
                             "a U is judged by the simple rule, as its row says."])
        return
    statements = summary_statements(analysis)
    doc.paragraph("The protocol declares no acceptance limits (an acceptance: section), so no "
                  "conformity is stated. What was measured, and how well (mean ± expanded "
                  "uncertainty U at 95 %; ISO figures as defined in their sections):",
                  intro=bool(statements))
    if statements:
        doc.bullets(statements)
