"""End to end: the NXT protocol as a manual run, `--yes` answers from stdin, frames replayed
from a folder of recorded images (rendered here at known poses) and measured by the tracker."""

from __future__ import annotations

import io
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from seeprobe.cli.app import main
from seeprobe.devices.manual import ManualSession, check_manual_config, diffdrive_prompt
from seeprobe.devices.operator import ScriptedOperator

REPO = Path(__file__).resolve().parents[1]
PROTOCOL = REPO / "protocols" / "nxt-arcs.yaml"
PLAN = [(c, t, s) for c in ("straight", "left", "right") for t in (1, 2) for s in ("start", "end")]


def true_pose(i: int) -> tuple[float, float, float]:
    """A distinct pose per recorded image (map frame, mm and degrees)."""
    return (150.0 + 45.0 * i, 250.0 + 17.0 * (i % 5), -30.0 + 11.0 * i)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    from seeprobe.vision.aruco_map import load_map
    from seeprobe.vision.camera_model import CameraModel, save_camera
    from seeprobe.vision.synthetic import overhead_camera_pose, render, robot_layers, sheet_layers

    root = tmp_path_factory.mktemp("nxt-recording")
    folder = root / "frames"
    folder.mkdir()
    aruco_map = load_map(REPO / "protocols" / "maps" / "nxt-a0.yaml")
    camera = CameraModel.from_focal(1000.0, (1280, 720))
    save_camera(camera, root / "CAMERA.yaml")
    T_cam_map = overhead_camera_pose(aruco_map, camera, 1100.0)
    layers = sheet_layers(aruco_map, T_cam_map)
    for i, _key in enumerate(PLAN):
        image = render(camera, layers + robot_layers(aruco_map, T_cam_map, true_pose(i)))
        cv2.imwrite(str(folder / f"frame{i + 1}.png"), image)  # frame1 .. frame12: natural order
    return root


def run(args: list[str], answers: str, monkeypatch, capsys) -> tuple[int, dict]:
    monkeypatch.setattr(sys, "stdin", io.StringIO(answers))
    code = main(args)
    captured = capsys.readouterr()
    doc = json.loads(captured.out) if captured.out.strip() else {}
    doc.setdefault("_stderr", captured.err)
    return code, doc


def manual_args(recording: Path, store: Path) -> list[str]:
    return ["run", str(PROTOCOL), "--store", str(store), "--yes", "--json",
            "--set", "device.driver=manual", "--set", "camera.driver=folder",
            "--set", f"camera.source={recording / 'frames'}",
            "--set", f"camera.calibration={recording / 'CAMERA.yaml'}",
            "--set", "repeats=2"]


def table(store: Path, run_id: str, capsys) -> pd.DataFrame:
    assert main(["export", run_id, "--store", str(store), "-o", str(store.with_suffix(".csv"))]) == 0
    capsys.readouterr()
    return pd.read_csv(store.with_suffix(".csv"))


def check_values(tab: pd.DataFrame, skipped: set[int]) -> None:
    for i, (cond, trial, sample) in enumerate(PLAN):
        row = tab[(tab.condition == cond) & (tab.trial == trial) & (tab["sample"] == sample)].iloc[0]
        if i in skipped:
            assert row.status == "failed" and row.reason == "skipped by the operator"
            continue
        x, y, theta = true_pose(i)
        assert row.status == "ok", row.reason
        assert abs(row.x_mm - x) < 1.5 and abs(row.y_mm - y) < 1.5, (i, row.x_mm, x, row.y_mm, y)
        assert abs((row.theta_deg - theta + 180) % 360 - 180) < 0.5


def test_manual_nxt_run_with_yes_answers_from_stdin(recording, tmp_path, monkeypatch, capsys):
    store = tmp_path / "runs.sqlite"
    # left #1 start is redone once, right #2 end is skipped; all else Enter
    answers = "\n" * 4 + "r\n\n" + "\n" * 6 + "s\n"
    t0 = time.monotonic()
    code, doc = run(manual_args(recording, store), answers, monkeypatch, capsys)
    assert code == 0, doc
    assert (doc["status"], doc["samples"], doc["failed"]) == ("completed", 12, 1)
    check_values(table(store, doc["run_id"], capsys), skipped={11})
    assert time.monotonic() - t0 < 60


def test_manual_run_quit_then_resume_replays_the_right_images(recording, tmp_path, monkeypatch, capsys):
    store = tmp_path / "runs.sqlite"
    code, doc = run(manual_args(recording, store), "\n" * 5 + "q\n", monkeypatch, capsys)
    assert code == 130 and "interrupted" in doc["error"]
    run_id = doc["error"].split("run ")[1].split()[0]
    code, doc = run(manual_args(recording, store) + ["--resume", run_id], "", monkeypatch, capsys)
    assert code == 0 and doc["samples"] == 12 and doc["recorded_now"] == 7
    check_values(table(store, run_id, capsys), skipped=set())


def test_manual_run_bad_source_is_exit_2_before_anything_runs(tmp_path, monkeypatch, capsys):
    args = ["run", str(PROTOCOL), "--store", str(tmp_path / "r.sqlite"), "--yes",
            "--set", "device.driver=manual", "--set", "camera.driver=folder",
            "--set", f"camera.source={tmp_path / 'missing'}"]
    code, doc = run(args, "", monkeypatch, capsys)
    assert code == 2
    assert "camera.source" in doc["_stderr"] and "is not a folder" in doc["_stderr"]
    assert not (tmp_path / "r.sqlite").exists() or "Traceback" not in doc["_stderr"]


def test_check_manual_config_and_rehearsal_prompts(tmp_path):
    assert check_manual_config({"driver": "synthetic"}, tmp_path) == []
    problems = check_manual_config({"driver": "video", "source": "x.avi", "map": "m.yaml"}, tmp_path)
    assert any("camera.map" in p for p in problems) and any("camera.source" in p for p in problems)
    err = io.StringIO()
    session = ManualSession({"driver": "synthetic"}, tmp_path, ScriptedOperator(io.StringIO("r\n\ns\n"), err))

    class Step:
        condition, trial, sample, frames = "left", 3, "end", 1

    prompt = diffdrive_prompt(Step, 20, "left")
    assert prompt == ("left trial 3/20: start the robot with its button (left program), "
                      "press Enter when it has stopped")
    assert session.run(Step, prompt) == ("simulate", None, {"operator": ["redo", "go"]})
    assert session.run(Step, prompt)[0] == "skipped"
    with pytest.raises(ValueError, match="needs an operator"):
        ManualSession({"driver": "synthetic"}, tmp_path, None)


def test_rendered_recording_is_trackable(recording):
    from seeprobe.vision.aruco_map import MapTracker, load_map
    from seeprobe.vision.camera_model import load_camera

    tracker = MapTracker(load_map(REPO / "protocols" / "maps" / "nxt-a0.yaml"),
                         load_camera(recording / "CAMERA.yaml"))
    result = tracker.track(recording / "frames" / "frame3.png")
    assert result.ok, result.error
    assert np.allclose([result.x_mm, result.y_mm], true_pose(2)[:2], atol=1.5)


def test_manual_run_from_a_recorded_video(recording, tmp_path, monkeypatch, capsys):
    """The same session recorded as a video (cv2.VideoWriter, MJPG): camera.driver=video."""
    video = tmp_path / "session.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (1280, 720))
    for i in range(len(PLAN)):
        grey = cv2.imread(str(recording / "frames" / f"frame{i + 1}.png"), cv2.IMREAD_GRAYSCALE)
        writer.write(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    writer.release()
    store = tmp_path / "runs.sqlite"
    args = [a.replace(str(recording / "frames"), str(video)).replace("camera.driver=folder",
                                                                      "camera.driver=video")
            for a in manual_args(recording, store)]
    code, doc = run(args, "", monkeypatch, capsys)
    assert code == 0, doc
    assert doc["samples"] == 12 and doc["failed"] == 0
    check_values(table(store, doc["run_id"], capsys), skipped=set())


def recorded_camera(section: dict, base_dir: Path):
    """A plugin's camera driver (the factory of a ``seeprobe.devices`` entry point)."""
    from seeprobe.devices.cameras import FolderCamera

    return FolderCamera(Path(section["source"]))


def test_a_plugin_camera_captures_in_a_manual_run(recording, tmp_path, monkeypatch, capsys):
    """A manual run with a plugin's camera measures its frames (not a rehearsal)."""
    from seeprobe.conventions import plugins

    builtin = plugins.drivers()
    plugin = plugins.Driver("recorded", "camera", factory=f"{__name__}:recorded_camera")
    monkeypatch.setattr(plugins, "drivers", lambda: {**builtin, ("camera", "recorded"): plugin})
    args = [a.replace("camera.driver=folder", "camera.driver=recorded")
            for a in manual_args(recording, tmp_path / "p.sqlite")]
    code, doc = run(args, "\n" * 12, monkeypatch, capsys)
    assert code == 0, doc
    assert (doc["status"], doc["samples"], doc["failed"]) == ("completed", 12, 0)
    check_values(table(tmp_path / "p.sqlite", doc["run_id"], capsys), skipped=set())
