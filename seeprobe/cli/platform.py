"""Five-axis platform commands: ``calibrate-platform``, ``predict-pose``, and the printed
summary of a five-axis analysis (``seeprobe analyze RUN_ID`` without ``--json``).

The work is :func:`seeprobe.api.calibrate_platform` / :func:`seeprobe.api.predict_pose`; the
analyses of five-axis runs are the kind's (:mod:`seeprobe.kinds.five_axis.analysis`).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Annotated

import typer

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import emit_json, fmt, lazy_bar, say, stderr_console, table
from seeprobe.cli.options import JsonOpt, SchedulerOpt, WorkersOpt

#: a length in µm as a table cell
_um = partial(fmt, digits=2, style="f")


@app.command("calibrate-platform")
def calibrate_platform_command(
    data_dir: Annotated[Path, typer.Argument(help="folder with motors.csv, images, camera.yaml")],
    platform: Annotated[Path, typer.Option("--platform", help="PLATFORM.yaml (nominal)")],
    output: Annotated[Path | None, typer.Option("-o", "--output", help="write MODEL.yaml")] = None,
    method: Annotated[str, typer.Option(
        help="gauss-newton (Eq. 19-20 of the five-axis paper, Calibration of five-axis motion "
             "platform based on monocular vision) or lm")] = "gauss-newton",
    fix: Annotated[list[str] | None, typer.Option("--fix", help="hold a parameter at nominal")
                   ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    encoder_noise_um: Annotated[float, typer.Option(
        help="standard uncertainty of the X, Y, Z motor values")] = 0.0,
    encoder_noise_deg: Annotated[float, typer.Option(
        help="standard uncertainty of the A, C motor values")] = 0.0,
    refine_camera: Annotated[bool, typer.Option(
        "--refine-camera/--no-refine-camera",
        help="identify the intrinsics with the geometry from the corners (the camera file's "
             "std as prior); on where the camera file states std")] = True,
    as_json: JsonOpt = False,
) -> None:
    """Identify the platform's geometric errors from recorded images and motor values."""
    with api.open_executor(workers, scheduler) as executor, lazy_bar(
            lambda n: f"measuring {n} images ({executor.workers} workers)") as bar:
        doc, _model = api.calibrate_platform(
            data_dir, platform, method=method, fix=tuple(fix or ()), executor=executor,
            encoder_noise_um=encoder_noise_um, encoder_noise_deg=encoder_noise_deg,
            refine_camera=refine_camera, output=output, on_image=bar, say=say)
    if as_json:
        emit_json(doc)
        return
    print_platform_summary(doc)


def _print_parameters(console, cal: dict) -> None:
    t = table(f"identified parameters (rank {cal['rank']}, condition number "
              f"{cal['condition_number']:.3g})", "name", "nominal", "identified", "std", "status")
    for p in cal["parameters"]:
        t.add_row(p["name"], f"{p['nominal']:.6g}", f"{p['identified']:.6g}", f"{p['std']:.3g}",
                  p["status"])
    console.print(t)


@app.command("predict-pose")
def predict_pose_command(
    model: Annotated[Path, typer.Argument(
        metavar="PLATFORM.yaml|MODEL.yaml", help="PLATFORM.yaml or MODEL.yaml")],
    motors: Annotated[Path, typer.Option("--motors", help="CSV: x_mm, y_mm, z_mm, a_deg, c_deg")],
    as_json: JsonOpt = False,
) -> None:
    """``T_cam_target`` predicted by the model for each row of motor values."""
    out = api.predict_pose(model, motors)
    if as_json:
        emit_json(out)
        return
    for i, row in enumerate(out):
        t = row["t_mm"]
        stderr_console.print(f"{row.get('image', i + 1)}: t_mm = [{t[0]:.4f}, {t[1]:.4f}, "
                             f"{t[2]:.4f}]", highlight=False)


def print_platform_summary(doc: dict, console=None) -> None:
    """Readable tables of a five-axis analysis document (``analyze`` without ``--json``)."""
    from rich.console import Console

    console = console or Console()
    cal = doc.get("calibration")
    if cal:
        _print_parameters(console, cal)
        v = cal.get("validation")
        if v:
            paper = "paper" in v
            t = table(f"validation circle ({v['n_poses']} poses), camera-relative (five-axis "
                      "paper Eq. 21-22)", "", "before mean", "before max", "after mean",
                      "after max", "reduction %",
                      *(("paper before → after (mean)",) if paper else ()), right=True)
            for key, unit, digits in (("position_error_um", "µm", 2),
                                      ("orientation_error_deg", "°", 4)):
                name, e, p = key.split("_")[0], v[key], v.get("paper", {}).get(key)
                t.add_row(f"{name} ({unit})", *(f"{e[w][m]:.{digits}f}" for w in ("before", "after")
                                                for m in ("mean", "max")),
                          f"{v['reduction_pct'][name]:.2f}",
                          *([f"{p['before']['mean']} → {p['after']['mean']}"] if paper else []))
            console.print(t)
        _print_truth_parts(console, cal)
        cov = cal.get("coverage")
        if cov:
            console.print(f"truth within 2 std: {cov['within_2std_pct']:.0f} %, within 4 std: "
                          f"{cov['within_4std_pct']:.0f} % ({cov['n']} parameters)")
    dist = doc.get("distance_check")
    if dist:
        t = table("single-axis distance checks, d_e = d_m − d_a (µm)", "axis", "steps",
                  "mean |d_e|", "max |d_e|", "vision max", "axis max", right=True)
        for axis, d in dist.items():
            t.add_row(axis, str(len(d["d_e_um"])), _um(d["mean_abs_um"]),
                      _um(d["max_abs_um"]), _um(d.get("vision_max_abs_um")),
                      _um(d.get("axis_max_abs_um")))
        console.print(t)
    iso = doc.get("iso9283")
    if iso:
        t = table("ISO 9283 pose accuracy / repeatability of T_cam_target", "pose", "n",
                  "AP_P (µm)", "RP_l (µm)", "RP drx/dry/drz (°)", right=True)
        for name, r in iso.items():
            rp = r.get("RP_orientation") or {}
            t.add_row(name, str(r["n"]), _um(r.get("AP_P_um")), _um(r.get("RP_l_um")),
                      " / ".join(f"{rp[k]:.4f}" for k in ("drx_deg", "dry_deg", "drz_deg")
                                 if rp.get(k) is not None))
        console.print(t)


def _print_truth_parts(console, cal: dict) -> None:
    """Method, the errors against the simulated truth, the camera placement, warnings."""
    method = cal.get("method", "two-step")
    console.print(f"method: {method}" + (
        " (the camera's intrinsics identified with the geometry from the corners)"
        if method == "refined-camera" else " (PnP poses with the camera file, then Φ)"),
        highlight=False)
    parts = [("", cal)] + ([("two-step ", cal["two_step"])] if cal.get("two_step") else [])
    for label, part in parts:
        vt, place = part.get("validation_true"), part.get("camera_placement")
        if vt:
            console.print(
                f"{label}platform error against the simulated truth, camera placement removed: "
                f"{vt['position_error_um']['mean']:.2f} µm mean / "
                f"{vt['orientation_error_deg']['mean']:.4f}° mean ({vt['n_poses']} validation "
                f"poses)", highlight=False)
        if place:
            console.print(f"{label}camera placement (the camera frame's unobservable pose): "
                          f"{place['rotation_mrad']:.3f} mrad, {place['offset_um']:.1f} µm",
                          highlight=False)
    ref = cal.get("camera_refinement") or {}
    for name, sep in (ref.get("separability") or {}).items():
        if not sep.get("separable"):
            console.print(f"camera {name}: {sep.get('note')}", highlight=False)
    if ref.get("applied") is False:
        console.print(f"camera not refined: {ref.get('reason')}", highlight=False)
    for w in cal.get("warnings") or []:
        console.print(f"warning: {w}", highlight=False)


__all__ = ["print_platform_summary"]
