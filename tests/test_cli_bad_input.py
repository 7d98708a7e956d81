"""Careless input to every command: one line, exit 2, no traceback, one JSON document."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from seeprobe.cli import main

REPO = Path(__file__).resolve().parents[1]
NXT = str(REPO / "protocols" / "nxt-arcs.yaml")
PLATFORM = str(REPO / "protocols" / "platforms" / "paper-platform.yaml")
CAMERA = str(REPO / "protocols" / "platforms" / "camera.yaml")


def cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def failed(capsys, *args: str, code: int = 2, internal: bool = False) -> str:
    """Run with --json: exit ``code``, one error document; without: one stderr line."""
    got, out, err = cli(capsys, *args, "--json")
    doc = json.loads(out)
    assert got == code and doc["exit_code"] == code, (got, out, err)
    assert ("internal error" in doc["error"]) == internal and "\n" not in doc["error"]
    got, out, err = cli(capsys, *args)
    assert got == code and out == "" and "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.endswith(doc["error"]), (last, doc["error"])  # markup is not eaten
    return doc["error"]


@pytest.mark.parametrize("text, message", [
    ("garbage:\n", "kind: missing field"),  # an empty value
    ("title: !foo x\nkind: diffdrive-runs\n", "title: could not determine a constructor"),
    ("a: &x [*x]\n", "a[0]: recursive alias"),
    ("a: &x {b: *x}\n", "a.b: recursive alias"),
    ("title: !!binary A@@\n", "title: failed to decode base64"),
])
def test_validate_odd_yaml_is_a_protocol_problem(capsys, tmp_path, text, message):
    bad = tmp_path / "p.yaml"
    bad.write_text(text)
    code, out, err = cli(capsys, "validate", str(bad))
    assert code == 2 and out == "" and "internal error" not in err
    assert f"{bad}:1: {message}" in err


@pytest.mark.parametrize("key", ["..", "conditions..repeats", ".repeats", "repeats."])
def test_set_with_an_empty_key_part(capsys, key):
    message = failed(capsys, "validate", NXT, "--set", f"{key}=3")
    assert message.startswith(f"--set {key}: empty part")


def test_opencv_camera_file_that_does_not_fit(capsys, tmp_path):
    img = tmp_path / "i.png"
    img.write_bytes(b"")
    cam = tmp_path / "cv.yaml"
    cam.write_text("%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n"
                   "   dt: d\n   data: [1, 2]\n")
    message = failed(capsys, "pose", str(img), "--camera", str(cam), "--target",
                     "checkerboard:7x7:25")
    assert message.startswith(f"{cam}: cannot be read as OpenCV FileStorage YAML")
    cam.write_text("%YAML:1.0\n---\ncamera_matrix: [[[\n")
    message = failed(capsys, "track", str(img), "--map", str(cam), "--camera", str(cam))
    cam.write_text("%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n"
                   "   dt: d\n   data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\ndist_coeff: !!opencv-matrix\n"
                   "   rows: 1\n   cols: 2\n   dt: d\n   data: [1, 2]\n")
    message = failed(capsys, "pose", str(img), "--camera", str(cam), "--target",
                     "checkerboard:7x7:25")
    # the "[k1, k2, ...]" of the message survives the console (it is not markup)
    assert message == f"{cam}: dist_coeff: expected 5 values [k1, k2, p1, p2, k3], got 2"


@pytest.mark.parametrize("command", [
    ["calibrate-camera", CAMERA, "--board", "checkerboard:7x7:25", "-o"],
    ["calibrate-platform", "nope", "--platform", PLATFORM, "-o"],
    ["reproduce", "five-axis", "-o"],
])
def test_output_on_a_pseudo_file_system_is_refused_before_work(capsys, command):
    # root may write anywhere by permission bits; /proc still refuses a new file
    message = failed(capsys, *command, "/proc/seeprobe-audit.out")
    assert message == "/proc/seeprobe-audit.out: cannot be written (No such file or directory)"


def test_check_writable_leaves_no_file_behind(tmp_path):
    from seeprobe.conventions.files import check_writable

    target = tmp_path / "new.csv"
    check_writable(target)
    assert not target.exists()
    target.write_text("kept")
    check_writable(target)
    assert target.read_text() == "kept"


def test_motors_csv_row_wider_than_header(capsys, tmp_path):
    motors = tmp_path / "m.csv"
    motors.write_text("x_mm,y_mm,z_mm,a_deg,c_deg\n1,2,3,4,5,6,7\n")
    message = failed(capsys, "predict-pose", PLATFORM, "--motors", str(motors))
    assert message == f"{motors}: cannot be read as CSV (a row has more fields than the header)"
    motors.write_text("x_mm,y_mm,z_mm,a_deg,c_deg\n1,2,3,4,5\n")
    code, out, _ = cli(capsys, "predict-pose", PLATFORM, "--motors", str(motors), "--json")
    assert code == 0 and len(json.loads(out)) == 1


def test_save_camera_keeps_the_old_file_when_the_write_fails(tmp_path, monkeypatch):
    from seeprobe.vision.camera_model import load_camera, save_camera

    camera = load_camera(CAMERA)
    target = tmp_path / "cam.yaml"
    target.write_text("old\n")

    def boom(self, *a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", boom)
    with pytest.raises(OSError):
        save_camera(camera, target)
    monkeypatch.undo()
    assert target.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [target]


def test_recursive_alias_in_a_platform_file(capsys, tmp_path):
    platform = tmp_path / "p.yaml"
    platform.write_text("axes: &x {x: *x}\n")
    motors = tmp_path / "m.csv"
    motors.write_text("x_mm,y_mm,z_mm,a_deg,c_deg\n1,2,3,4,5\n")
    message = failed(capsys, "predict-pose", str(platform), "--motors", str(motors))
    assert message.startswith(f"{platform}:1: axes.x: ")


def test_camera_file_with_wrong_types_of_rms_and_std(capsys, tmp_path):
    cam = tmp_path / "c.yaml"
    base = "camera_matrix: [[1,0,0],[0,1,0],[0,0,1]]\ndist_coeffs: [0,0,0,0,0]\n"
    img = tmp_path / "i.png"
    img.write_bytes(b"")
    for extra, message in (("rms_px: true\n", "rms_px: expected a number"),
                           ("std: {fx: abc}\n", "std.fx: expected a number, got 'abc'")):
        cam.write_text(base + extra)
        assert failed(capsys, "pose", str(img), "--camera", str(cam), "--target",
                      "checkerboard:7x7:25") == f"{cam}: {message}"


def test_another_programs_sqlite_file_is_not_a_store(capsys, tmp_path):
    import sqlite3

    db = tmp_path / "other.sqlite"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE runs (x INTEGER)")  # a clash with the store's own table
    con.commit()
    con.close()
    expected = f"{db}: is not a seeprobe store (an SQLite file with other tables: runs)"
    for args in (["runs"], ["export", "r1"], ["analyze", "r1"],
                 ["run", NXT, "--set", "measurement=ideal"]):
        assert failed(capsys, *args, "--store", str(db)) == expected
    con = sqlite3.connect(db)
    tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master")]
    mode = con.execute("PRAGMA journal_mode").fetchone()[0]
    con.close()
    assert tables == ["runs"] and mode == "delete"  # the file is left as it was


def test_export_keeps_the_old_csv_when_the_disk_fills(capsys, tmp_path, monkeypatch):
    import pandas as pd

    store = tmp_path / "s.sqlite"
    code, out, _ = cli(capsys, "run", NXT, "--set", "measurement=ideal", "--set",
                       "repeats=1", "--store", str(store), "--json")
    run_id = json.loads(out)["run_id"]
    target = tmp_path / "t.csv"
    target.write_text("old\n")

    def full(self, path, **kwargs):
        Path(path).write_text("half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_csv", full)
    message = failed(capsys, "export", run_id, "--store", str(store), "-o", str(target),
                     code=1)
    assert message == f"{target}: cannot be written (No space left on device)"
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir() if "t.csv" in p.name) == ["t.csv"]


def test_report_of_a_run_whose_id_holds_a_dot(capsys, tmp_path):
    protocol = tmp_path / "nxt.v2.yaml"
    protocol.write_text(Path(NXT).read_text())
    store = tmp_path / "s.sqlite"
    code, out, _ = cli(capsys, "run", str(protocol), "--set", "measurement=ideal", "--set",
                       "repeats=3", "--set", f"camera.map={REPO / 'protocols/maps/nxt-a0.yaml'}",
                       "--store", str(store), "--json")
    run_id = json.loads(out)["run_id"]
    assert code == 0 and run_id.startswith("nxt.v2-")
    pdf = tmp_path / "r.pdf"
    code, out, err = cli(capsys, "report", run_id, "--store", str(store), "-o", str(pdf),
                         "--json")
    assert code == 0 and json.loads(out)["pages"] > 0 and pdf.stat().st_size > 0, err
    assert failed(capsys, "report", "nope.v2", "--store", str(store), "-o", str(pdf)).startswith(
        f"no run 'nope.v2' in store {store}")


def test_seed_beyond_the_stores_integers(capsys, tmp_path):
    big = str(2**63)
    message = failed(capsys, "run", NXT, "--seed", big, "--store", str(tmp_path / "s.sqlite"))
    assert message.startswith("--set seed: Input should be less than or equal to") and \
        not (tmp_path / "s.sqlite").exists()


def test_an_unexpected_multi_line_exception_is_one_line(capsys, monkeypatch):
    import seeprobe.api as api

    def broken(*args, **kwargs):
        raise ValueError("first line\n  second line\n")

    monkeypatch.setattr(api, "load_protocol", broken)
    message = failed(capsys, "run", NXT, code=1, internal=True)
    assert message.startswith("internal error: ValueError: first line; second line; (set")


def test_nxt_data_folder_with_binary_marker_files(capsys, tmp_path):
    (tmp_path / "start.txt").write_bytes(b"ELF\x00\xd0\xff" * 10)
    message = failed(capsys, "analyze", str(tmp_path))
    assert message == f"{tmp_path / 'start.txt'}: is not UTF-8 text (byte 4), expected marker lines"


def test_five_axis_run_analysis_refuses_bad_settings(capsys, tmp_path):
    store = tmp_path / "s.sqlite"
    code, out, _ = cli(capsys, "run", str(REPO / "protocols" / "five-axis-calibration.yaml"),
                       "--set", "measurement=ideal", "--set", "identification.poses=12",
                       "--set", "validation.poses=4", "--store", str(store), "--json")
    run_id = json.loads(out)["run_id"]
    for flags, message in ((["--outliers", "bogus"], "outlier policy 'bogus': expected"),
                           (["--metric", "nope"], "unknown metric 'nope'"),
                           (["--alpha", "7"], "alpha 7.0 must lie in (0, 1)"),
                           (["--pairs", "x"], "pairs 'x': expected one of")):
        assert failed(capsys, "analyze", run_id, "--store", str(store), *flags).startswith(
            message)
    code, out, _ = cli(capsys, "analyze", run_id, "--store", str(store), "--json")
    assert code == 0 and json.loads(out)["calibration"]["rank"] > 0


def test_plan_time_problems_name_file_and_line(capsys, tmp_path):
    code, out, err = cli(capsys, "validate", NXT, "--set", "device.driver=grbl")
    assert code == 2 and out == ""
    assert err.strip() == (f"{NXT}:17: device.driver: grbl drives machine axes; diffdrive-runs"
                           " takes simulated or manual")
    message = failed(capsys, "run", NXT, "--set", "device.driver=grbl", "--store",
                     str(tmp_path / "s.sqlite"))
    assert message.startswith(f"{NXT}:17: device.driver: grbl")


def test_protocol_problems_are_printed_as_text_not_markup(capsys, tmp_path):
    bad = tmp_path / "p.yaml"
    bad.write_text('title: t\nkind: diffdrive-runs\nrepeats: "[red]x"\nconditions: [{name: a}]\n')
    code, _, err = cli(capsys, "validate", str(bad))
    assert code == 2 and "(got '[red]x')" in err
    code, _, err = cli(capsys, "validate", NXT, "--set", "conditions=[nope]")
    assert code == 2 and "got '[nope]'" in err


def test_inline_platform_camera_without_dist_coeffs(capsys, tmp_path):
    text = Path(PLATFORM).read_text().replace(
        "camera: camera.yaml", "camera: {camera_matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}")
    platform = tmp_path / "p.yaml"
    platform.write_text(text)
    data = tmp_path / "data"
    data.mkdir()
    (data / "a.png").write_bytes(b"")
    (data / "motors.csv").write_text("image,x_mm,y_mm,z_mm,a_deg,c_deg\n" + "".join(
        f"a.png,{i},{i % 3},{i % 5},{5 * (i % 7) - 15},{40 * i - 170}\n" for i in range(10)))
    message = failed(capsys, "calibrate-platform", str(data), "--platform", str(platform),
                     "--workers", "0")
    assert message.endswith(f"{platform}: camera: dist_coeffs: missing")


@pytest.mark.parametrize("setting, field", [
    ("device.streaming=bulk", "device.streaming"),
    ("device.feed_mm_min=0", "device.feed_mm_min"),
    ("conditions.straight.name=curvy", "conditions.curvy: path: missing"),
])
def test_bad_device_and_condition_settings_name_the_field(capsys, setting, field):
    assert field in failed(capsys, "validate", NXT, "--set", setting)
