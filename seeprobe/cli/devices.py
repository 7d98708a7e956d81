"""``devices``: the serial ports (pyserial's list_ports) and the cameras that open."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.console import Console

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import emit_json, stderr_console, table
from seeprobe.cli.options import JsonOpt


@app.command("devices")
def devices_cmd(
    json_: JsonOpt = False,
    probe: Annotated[bool, typer.Option("--probe", help="open each serial port and read its GRBL "
                                        "banner (resets an Arduino)")] = False,
    baud: Annotated[int, typer.Option("--baud", help="line speed for --probe")] = 115200,
    max_index: Annotated[int, typer.Option("--max-index", help="camera indices tried where "
                                           "there is no /dev/video*")] = 4,
) -> None:
    """List serial ports (for device.port) and the cameras that open (for camera.source)."""
    doc = api.list_devices(probe=probe, baud=baud, max_index=max_index)
    if json_:
        emit_json(doc)
        return
    ports, cameras = doc["serial_ports"], doc["cameras"]
    console = Console()
    if ports:
        grid = table("Serial ports (use as --set device.port=PORT)", "port", "description",
                     "vid:pid", "usually", *(("GRBL banner",) if probe else ()))
        for p in ports:
            grid.add_row(p["port"], p["description"] or "",
                         f"{p['vid']}:{p['pid']}" if p["vid"] else "", p["usual_board"] or "",
                         *([p["grbl_banner"] or "no banner"] if probe else []))
        console.print(grid)
    else:
        stderr_console.print("no serial ports found (is the controller plugged in and powered?)")
    if cameras:
        grid = table("Cameras (use as --set camera.driver=opencv --set camera.source=SOURCE)",
                     "source", "backend", "frame", "size", "fps", "autofocus")
        for c in cameras:
            grid.add_row(str(c["source"]), c["backend"], "ok" if c["frame_ok"] else "no frame",
                         "x".join(map(str, c["image_size"])), f"{c['fps']:g}", f"{c['autofocus']:g}")
        console.print(grid)
    else:
        stderr_console.print(f"no camera opens ({doc['cameras_tried']} tried)")
