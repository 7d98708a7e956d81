"""The serial ports (pyserial's ``list_ports``) and the cameras that open on this computer."""

from __future__ import annotations

import glob
import sys
from typing import Any

#: USB bridges found on GRBL/grblHAL boards (VID, PID) -> what it usually is.
KNOWN_BRIDGES: dict[tuple[int, int | None], str] = {
    (0x2341, None): "Arduino (Grbl on an Uno/Mega)",
    (0x2A03, None): "Arduino clone (Grbl)",
    (0x1A86, 0x7523): "CH340 USB-serial (Grbl clone boards)",
    (0x1A86, 0x55D4): "CH9102 USB-serial",
    (0x0403, 0x6001): "FTDI FT232 USB-serial",
    (0x0403, 0x6015): "FTDI FT231X USB-serial",
    (0x10C4, 0xEA60): "CP210x USB-serial (ESP32 grblHAL boards)",
    (0x0483, 0x5740): "STM32 virtual COM port (grblHAL)",
    (0x16C0, 0x0483): "Teensy serial (grblHAL on iMXRT1062)",
    (0x2E8A, None): "Raspberry Pi RP2040 (grblHAL)",
}


def describe_bridge(vid: int | None, pid: int | None) -> str | None:
    """What a USB bridge usually is.

    Examples
    --------
    >>> describe_bridge(0x1A86, 0x7523)
    'CH340 USB-serial (Grbl clone boards)'
    >>> describe_bridge(0x2341, 0x0043), describe_bridge(None, None)
    ('Arduino (Grbl on an Uno/Mega)', None)
    """
    return KNOWN_BRIDGES.get((vid, pid)) or KNOWN_BRIDGES.get((vid, None))  # no vid: None


def list_serial_ports(probe: bool = False, baud: int = 115200) -> list[dict[str, Any]]:
    """Serial ports pyserial sees; with ``probe`` each is opened and its GRBL banner read (an
    Arduino resets when its port opens: probe only what is not running a job)."""
    from serial.tools import list_ports

    ports = []
    for info in sorted(list_ports.comports(), key=lambda p: p.device):
        entry: dict[str, Any] = {
            "port": info.device,
            "description": info.description if info.description != "n/a" else None,
            "hwid": info.hwid if info.hwid != "n/a" else None,
            "vid": f"{info.vid:04x}" if info.vid is not None else None,
            "pid": f"{info.pid:04x}" if info.pid is not None else None,
            "serial_number": info.serial_number,
            "manufacturer": info.manufacturer,
            "product": info.product,
            "location": info.location,
            "usual_board": describe_bridge(info.vid, info.pid),
        }
        if probe:
            from seeprobe.devices.grbl import probe_banner

            entry["grbl_banner"] = probe_banner(info.device, baud=baud)
        ports.append(entry)
    return ports


def _camera_candidates(max_index: int) -> list[int | str]:
    if sys.platform.startswith("linux"):
        from seeprobe.devices.cameras import natural_key

        return sorted(glob.glob("/dev/video*"), key=natural_key)
    return list(range(max_index + 1))


def list_cameras(max_index: int = 4) -> tuple[list[dict[str, Any]], int]:
    """Cameras that open and deliver a frame; also how many candidates were tried."""
    import cv2

    from seeprobe.devices.cameras import quiet_opencv

    found = []
    candidates = _camera_candidates(max_index)
    for source in candidates:
        with quiet_opencv():
            cap = cv2.VideoCapture(source)
            try:
                if not cap.isOpened():
                    continue
                ok, _frame = cap.read()
                found.append({
                    "source": source,
                    "backend": cap.getBackendName(),
                    "frame_ok": bool(ok),
                    "image_size": [int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                                   int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))],
                    "fps": float(cap.get(cv2.CAP_PROP_FPS)),
                    "autofocus": float(cap.get(cv2.CAP_PROP_AUTOFOCUS)),
                })
            finally:
                cap.release()
    return found, len(candidates)
