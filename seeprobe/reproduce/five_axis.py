"""The five-axis paper: its own numbers against each other, and a simulation at its error scale.

The paper publishes no data. What can be checked from the text alone is checked (the reductions
are (before - after)/before of its own means; its conclusion's "reduced by 22.33 um" is the
after-value, not the reduction). The rest is recomputed by simulating the paper's platform at its
error scale through seeprobe's five-axis kinds (protocols ``five-axis-calibration`` and
``single-axis-distance``) and comparing the analysis JSON with the paper: before-calibration
errors within a factor of two, after-calibration errors at most the paper's, reductions at least
the paper's, single-axis errors below its bounds. When the five-axis protocols are
not available the rows say ``not recomputable`` with the reason.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from seeprobe.conventions import at_path
from seeprobe.reproduce.result import ReproductionResult, Row, Tolerance, compare, difference
from seeprobe.reproduce.spec import ANALYSIS_DIR, StudySpec, load_spec, simulated_run

__all__ = ["five_axis_rows", "reproduce_five_axis", "run_platform_protocol"]

#: published id -> path into the analysis JSON of a calibration run
CALIBRATION_PATHS = {
    "position.before.mean": ("validation", "position_error_um", "before", "mean"),
    "position.before.max": ("validation", "position_error_um", "before", "max"),
    "position.after.mean": ("validation", "position_error_um", "after", "mean"),
    "position.after.max": ("validation", "position_error_um", "after", "max"),
    "orientation.before.mean": ("validation", "orientation_error_deg", "before", "mean"),
    "orientation.before.max": ("validation", "orientation_error_deg", "before", "max"),
    "orientation.after.mean": ("validation", "orientation_error_deg", "after", "mean"),
    "orientation.after.max": ("validation", "orientation_error_deg", "after", "max"),
    "reduction.position": ("validation", "reduction_pct", "position"),
    "reduction.orientation": ("validation", "reduction_pct", "orientation"),
}


def _methods(calibration: dict | None) -> tuple[dict | None, dict | None]:
    """``(two-step, refined)`` parts of a calibration document: the paper's method (the
    document itself when the camera was not refined) and the refined one (or None)."""
    if isinstance(calibration, dict) and isinstance(calibration.get("two_step"), dict):
        return calibration["two_step"], calibration
    return calibration, None


def _direction(published: float, recomputed: float) -> str:
    """``"12 % above the published value"``."""
    d = recomputed - float(published)
    pct = 100.0 * abs(d) / abs(float(published)) if published else float("inf")
    return f"{pct:.0f} % {'above' if d > 0 else 'below'} the published value"


def _internal_rows(spec: StudySpec) -> list[Row]:
    """The paper's numbers against each other."""
    rows = []
    for what in ("position", "orientation"):
        before = float(spec.value(f"{what}.before.mean"))
        after = float(spec.value(f"{what}.after.mean"))
        pub = spec[f"reduction.{what}"]
        rows.append(compare(f"reduction.{what}.internal",
                            f"{pub.quantity} from the paper's own means ({pub.source})",
                            pub.value, 100.0 * (before - after) / before,
                            Tolerance(abs=0.01),
                            note=f"(before - after)/before = ({before:g} - {after:g})/{before:g}"))
    pub = spec["conclusion.position_reduced_by_um"]
    before = float(spec.value("position.before.mean"))
    after = float(spec.value("position.after.mean"))
    rows.append(Row("conclusion.position_reduced_by_um", f"{pub.quantity} ({pub.source})",
                    pub.value, before - after, difference(pub.value, before - after),
                    "inconsistent", note=f"section 5 gives {before:g} -> {after:g} um: reduced"
                    f" TO {after:g}, BY {before - after:.2f} um"))
    return rows


def five_axis_rows(
    spec: StudySpec, calibration: dict | None, distance_check: dict | None, *,
    calibration_reason: str | None = None, distance_reason: str | None = None,
) -> list[Row]:
    """Rows from a calibration run's and a distance-check run's analysis JSON.

    Parameters
    ----------
    spec : the parsed ``analysis/five-axis.yaml``.
    calibration : the ``calibration`` object of ``seeprobe analyze RUN --json``, with
        ``validation.position_error_um.before.mean`` etc.; None when not available.
    distance_check : the ``distance_check`` object (``{"X": {"max_abs_um": ...}, ...}``).
    calibration_reason, distance_reason : why a None input is missing (goes into the notes).
    """
    rows = _internal_rows(spec)
    paper_method, refined = _methods(calibration)
    for id, path in CALIBRATION_PATHS.items():
        pub = spec[id]
        quantity = f"{pub.quantity} ({pub.source}) [simulated platform, two-step method]"
        value = at_path(paper_method, path)
        if value is None:
            why = calibration_reason or f"the calibration JSON has no {'.'.join(path)}"
            rows.append(Row(id, quantity, pub.value, None, None, "not recomputable", why))
            continue
        note = f"tolerance from: {pub.extra.get('tolerance_source', 'not stated')}"
        other = at_path(refined, path)
        if other is not None:
            note += f"; the refined method (camera identified with the geometry) on the same" \
                    f" data: {float(other):.4g}"
        true_path = ("validation_true",) + path[1:]
        if path[2:3] == ("after",) and at_path(paper_method, true_path) is not None:
            note += (f"; against the simulated truth, camera placement removed: two-step "
                     f"{float(at_path(paper_method, true_path)):.4g}"
                     + (f", refined {float(at_path(refined, true_path)):.4g}"
                        if at_path(refined, true_path) is not None else ""))
        rows.append(compare(id, quantity, pub.value, float(value), pub.tolerance, note=note,
                            why_differs=_direction(pub.value, float(value))))
    for axis in ("X", "Y", "Z"):
        id = f"single_axis.{axis}.max_abs_um"
        pub = spec[id]
        quantity = f"{pub.quantity} ({pub.source}) [simulated platform]"
        entry = at_path(distance_check, (axis,))
        value = at_path(entry, ("max_abs_um",))
        if value is None:
            why = distance_reason or f"the distance-check JSON has no {axis}.max_abs_um"
            rows.append(Row(id, quantity, pub.value, None, None, "not recomputable", why))
            continue
        mean_abs = at_path(entry, ("mean_abs_um",))
        rows.append(compare(id, quantity, pub.value, float(value), pub.tolerance,
                            note=(f"mean |d_e| {float(mean_abs):.2f} um; " if mean_abs is not None
                                  else "") + "10 steps of 1 mm, d_e = d_m - d_a"
                            + ("; the Z steps move away from best focus, as in the paper's"
                               " Fig. 6, whose 10 um claim assumes a well-focused Z"
                               if axis == "Z" else ""),
                            why_differs="the simulated check exceeds the paper's bound"))
    return rows


def run_platform_protocol(protocol: Path, overrides: list[str] | tuple[str, ...] = ()) -> dict:
    """Run a five-axis protocol in-process and return its analysis JSON document.

    The run goes to a temporary store; the analysis is the one ``seeprobe analyze`` prints
    (:func:`seeprobe.api.analyze_run`).

    Raises
    ------
    LookupError
        When the protocol is not in the project.
    RuntimeError
        When the simulated run does not complete.
    """
    if not protocol.is_file():
        raise LookupError(f"{protocol.relative_to(ANALYSIS_DIR.parent)} is not in the project")
    from seeprobe import api

    with simulated_run(protocol, overrides, "five-axis") as (_, store, run_id):
        return api.analyze_run(store, run_id)


def reproduce_five_axis(*, overrides: list[str] | tuple[str, ...] | None = None,
                        simulate: bool = True, figures: bool = True) -> ReproductionResult:
    """Audit the paper's numbers; simulate its platform unless ``simulate`` is false."""
    spec = load_spec("five-axis")
    params = spec.raw.get("parameters") or {}
    ov = list(params.get("overrides") or []) if overrides is None else list(overrides)

    def simulated(protocol_key: str, section: str) -> tuple[dict | None, str | None]:
        """One section of a simulated run's analysis, or ``None`` and the reason."""
        if not simulate:
            return None, "not simulated (simulate=False)"
        try:
            doc = run_platform_protocol(ANALYSIS_DIR.parent / params[protocol_key], ov)
        except (LookupError, RuntimeError) as exc:
            return None, f"not simulated: {exc}"
        part = doc.get(section)
        return part, None if part else f"the analysis JSON has no {section!r}"

    calibration, cal_reason = simulated("calibration_protocol", "calibration")
    distance, dist_reason = simulated("distance_protocol", "distance_check")
    rows = five_axis_rows(spec, calibration, distance, calibration_reason=cal_reason,
                          distance_reason=dist_reason)
    stands = spec.raw.get("simulation_stands_for") or {}
    findings = [
        "Simulated conditions behind the recomputed values: " + _conditions(calibration, ov)
        + ". The recomputed values are the paper's two-step method (" + str(params.get(
            "method_recomputed", "two-step")) + "); it is a simulation, not the paper's data.",
        "The paper's reductions follow from its own means ((108.70 - 22.33)/108.70 = 79.46 %,"
        " (0.265 - 0.0357)/0.265 = 86.53 %), but its conclusion says the error was 'reduced by"
        " 22.33 um, from 108.70 um': reduced to 22.33, by 86.37 um.",
        "What the simulation stands for: " + "; ".join(f"{k} = {v}" for k, v in stands.items())
        + ".",
    ]
    if calibration:
        ident = calibration.get("identification") or {}
        cov = calibration.get("coverage") or {}
        findings.append(
            f"Simulated identification: {ident.get('n_poses', '?')} poses,"
            f" {ident.get('method', '?')}, {ident.get('iterations', '?')} iterations; rank"
            f" {calibration.get('rank')} of {calibration.get('n_parameters')} parameters,"
            f" condition number {float(calibration.get('condition_number') or np.nan):.0f};"
            f" identified parameters within 2 std of the hidden truth:"
            f" {cov.get('within_2std_pct', float('nan')):.0f} %. The paper states neither its"
            " number of poses, its parameter set's identifiability nor any uncertainty.")
        findings.append(_methods_finding(calibration, spec))
    figs: list = []
    if figures and calibration:
        figs.extend(_figures(calibration, spec))
    provenance = {"raw data": "none published",
                  "calibration protocol": params.get("calibration_protocol"),
                  "distance protocol": params.get("distance_protocol"),
                  "overrides": ", ".join(ov) or "none",
                  "calibration": "simulated" if calibration else cal_reason,
                  "distance check": "simulated" if distance else dist_reason}
    return ReproductionResult("five-axis", tuple(rows), tuple(findings), tuple(figs), spec.title,
                              provenance)


def _methods_finding(calibration: dict, spec: StudySpec) -> str:
    """The two methods on the same simulated data, camera-relative and against the truth."""
    def fmt(part: dict | None) -> str:
        if not part:
            return "not available"
        v, vt = part.get("validation") or {}, part.get("validation_true") or {}
        pl = part.get("camera_placement") or {}

        def g(node: dict, *keys: str) -> float:
            x = at_path(node, keys)
            return float("nan") if x is None else float(x)
        return (f"camera-relative {g(v, 'position_error_um', 'before', 'mean'):.2f} -> "
                f"{g(v, 'position_error_um', 'after', 'mean'):.2f} um and "
                f"{g(v, 'orientation_error_deg', 'before', 'mean'):.4f} -> "
                f"{g(v, 'orientation_error_deg', 'after', 'mean'):.4f} deg; against the "
                f"simulated truth with the camera placement removed "
                f"{g(vt, 'position_error_um', 'mean'):.2f} um / "
                f"{g(vt, 'orientation_error_deg', 'mean'):.4f} deg (placement "
                f"{g(pl, 'rotation_mrad'):.3f} mrad, {g(pl, 'offset_um'):.0f} um)")
    two, refined = _methods(calibration)
    hypothesis = (spec.raw.get("simulation_conditions") or {}).get("hypothesis")
    return ("Two-step method (the paper's): " + fmt(two) + ". Camera refined with the geometry,"
            " same data: " + fmt(refined) + "."
            + (f" Hypothesis these conditions support: {hypothesis}" if hypothesis else ""))


def _conditions(calibration: dict | None, overrides: list[str]) -> str:
    """The simulated real-rig conditions, in words (the protocol's defaults unless overridden)."""
    from seeprobe.kinds.five_axis.schema import RigErrors

    sizes = RigErrors().model_dump()
    for o in overrides:
        key, _, value = o.partition("=")
        if key.startswith("device.rig_errors."):
            sizes[key.rsplit(".", 1)[1]] = float(value)
    text = ", ".join(f"{k} {v:g}" for k, v in sizes.items())
    cam = [o for o in overrides if o.startswith("camera.calibration_error")]
    off = [o for o in overrides if o.startswith("device.unmodelled_errors=false")]
    if off:
        return "the exact model (device.unmodelled_errors false: no real-rig errors)"
    return (f"real-rig errors {text}; camera file off from the true camera by "
            + (", ".join(cam) if cam else "one draw of its stated std")
            + (f"; overrides {', '.join(overrides)}" if overrides else ""))


def _figures(calibration: dict, spec: StudySpec) -> list:
    """Before/after mean and max errors: the simulated platform beside the paper."""
    from matplotlib.figure import Figure

    v = calibration.get("validation") or {}
    fig = Figure(figsize=(7.0, 3.2))
    for k, (what, key, unit) in enumerate((("position", "position_error_um", "um"),
                                           ("orientation", "orientation_error_deg", "deg"))):
        ax = fig.add_subplot(1, 2, k + 1)
        labels = ["before mean", "before max", "after mean", "after max"]
        paper = [float(spec.value(f"{what}.{w}.{s}")) for w in ("before", "after")
                 for s in ("mean", "max")]
        sim = [at_path(v, (key, w, s)) for w in ("before", "after") for s in ("mean", "max")]
        x = np.arange(4)
        ax.bar(x - 0.2, paper, 0.4, label="paper")
        ax.bar(x + 0.2, [np.nan if s is None else s for s in sim], 0.4,
               label="simulated platform")
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=30, fontsize=7)
        ax.set_ylabel(f"{what} error ({unit})", fontsize=8)
        ax.legend(fontsize=6)
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return [(fig, "Validation circle (200 poses), before and after calibration: the paper's"
                  " Figs. 12-13 means and maxima beside the simulated platform's")]
