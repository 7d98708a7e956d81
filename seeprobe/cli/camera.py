"""``calibrate-camera`` and ``track``: the camera's commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import emit_json, finish_batch, image_progress, say, warn
from seeprobe.cli.options import JsonOpt, SchedulerOpt, StrictOpt, WorkersOpt


@app.command("calibrate-camera")
def calibrate_camera(
    images: Annotated[list[Path], typer.Argument(help="images of the board", show_default=False)],
    board: Annotated[str, typer.Option("--board", help="checkerboard:COLSxROWS:PITCH_MM (inner "
                                       "corners) or charuco:SXxSY:SQUARE_MM:MARKER_MM:DICT")],
    output: Annotated[Path | None, typer.Option("-o", "--output",
                                                help="write CAMERA.yaml here")] = None,
    fix_k3: Annotated[bool, typer.Option("--fix-k3", help="keep k3 = 0")] = False,
    zero_tangent: Annotated[bool, typer.Option("--zero-tangent",
                                               help="keep p1 = p2 = 0")] = False,
    detector: Annotated[str, typer.Option(
        "--detector", help="checkerboard corners: opencv (findChessboardCorners + "
        "cornerSubPix) or robust (noise-robust detector); ChArUco: CharucoDetector")] = "opencv",
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Zhang calibration (k1 k2 p1 p2 k3) from checkerboard or ChArUco views."""
    result = api.calibrate_camera(images, board, detector=detector, fix_k3=fix_k3,
                                  zero_tangent=zero_tangent, output=output, workers=workers,
                                  scheduler=scheduler, progress=image_progress, say=say)
    for w in result.warnings:
        warn(w)
    if as_json:
        emit_json(result)
        return
    out = Console()
    K = result.camera
    out.print(f"RMS reprojection error {result.rms_px:.3f} px over {result.images_used} views "
              f"({len(result.images_rejected)} rejected)", highlight=False)
    table = Table("parameter", "value", "std")
    values = [K.fx, K.fy, K.cx, K.cy, *K.dist_coeffs]
    for key, v in zip(("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"), values,
                      strict=True):
        std = result.std.get(key)
        # a std of 0 (or none) is a parameter held fixed, not one known exactly
        table.add_row(key, f"{v:.6g}", f"{std:.2g}" if std else "fixed")
    out.print(table)


@app.command("track")
def track(
    images: Annotated[list[Path], typer.Argument(help="images of the map", show_default=False)],
    map_path: Annotated[Path, typer.Option("--map", help="MAP.yaml")],
    camera_path: Annotated[Path | None, typer.Option("--camera", help="CAMERA.yaml (without "
                                                     "one: a sheet-plane homography)")] = None,
    refine: Annotated[str, typer.Option("--refine", help="corner refinement: edges | subpix "
                                        "| none")] = "edges",
    strict: StrictOpt = False,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Robot pose (x_mm, y_mm, theta_deg) on an ArUco map, one result per image."""
    results = api.track(images, map_path, camera_path, refine=refine, workers=workers,
                        scheduler=scheduler, progress=image_progress, warn=warn)
    if as_json:
        emit_json([r.to_dict() for r in results])
    else:
        _print_track_table(results)
    finish_batch(sum(r.ok for r in results), len(results), strict=strict)


def _print_track_table(results) -> None:
    """One row per image; the uncertainties too where the terminal has room."""
    out = Console()
    wide = out.width >= 120  # the uncertainties where there is room (always in --json)
    cols = ("x_mm", "y_mm", "theta_deg") + (("u_x_mm", "u_y_mm", "u_theta_deg") if wide else ())
    table = Table()
    table.add_column("image", overflow="fold")
    for col in ("ok", *cols):
        table.add_column(col, no_wrap=True, justify="left" if col == "ok" else "right")
    table.add_column("error", overflow="fold")

    def cell(r, col: str) -> str:
        value = getattr(r, col)
        return "" if value is None else format(value, ".4f" if col.startswith("u_") else ".3f")

    for r in results:
        table.add_row(str(r.image), "yes" if r.ok else "no", *(cell(r, c) for c in cols),
                      r.error or "")
    out.print(table)
