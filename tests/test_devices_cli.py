"""``seeprobe devices``: serial ports from pyserial's list_ports, cameras that open."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
from serial.tools.list_ports_common import ListPortInfo

from seeprobe.cli.app import main
from seeprobe.devices import ports as devices_ports

sys.path.insert(0, str(Path(__file__).parent))
from grbl_emulator import GrblEmulator  # noqa: E402


def fake_port(device: str, vid=None, pid=None) -> ListPortInfo:
    info = ListPortInfo(device)
    info.vid, info.pid, info.description = vid, pid, "USB2.0-Serial" if vid else "n/a"
    return info


def test_devices_json_lists_ports_and_cameras_that_open(monkeypatch, tmp_path, capsys):
    video = tmp_path / "cam.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (32, 24))
    writer.write(np.zeros((24, 32, 3), np.uint8))
    writer.release()
    monkeypatch.setattr("serial.tools.list_ports.comports",
                        lambda: [fake_port("/dev/ttyUSB0", 0x1A86, 0x7523), fake_port("/dev/ttyS0")])
    monkeypatch.setattr(devices_ports, "_camera_candidates",
                        lambda max_index: [str(video), str(tmp_path / "video9")])
    assert main(["devices", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [p["port"] for p in doc["serial_ports"]] == ["/dev/ttyS0", "/dev/ttyUSB0"]
    usb = doc["serial_ports"][1]
    assert (usb["vid"], usb["pid"]) == ("1a86", "7523") and "CH340" in usb["usual_board"]
    assert doc["cameras_tried"] == 2
    assert [c["source"] for c in doc["cameras"]] == [str(video)]
    assert doc["cameras"][0]["frame_ok"] and doc["cameras"][0]["image_size"] == [32, 24]


def test_devices_probe_reads_the_grbl_banner(monkeypatch, capsys):
    with GrblEmulator() as emu:
        monkeypatch.setattr("serial.tools.list_ports.comports", lambda: [fake_port(emu.port)])
        monkeypatch.setattr(devices_ports, "_camera_candidates", lambda max_index: [])
        assert main(["devices", "--probe"]) == 0
        out = capsys.readouterr()
        assert emu.port in out.out and "Grbl 1.1h" in out.out
        assert "no camera opens (0 tried)" in out.err
        assert not any(line.startswith(("$X", "G")) for line in emu.lines)  # nothing but a look
