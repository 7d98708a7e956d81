"""Bad five-axis input is refused with one clear line and exit 2, before any motion."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from seeprobe.cli import main

REPO = Path(__file__).resolve().parents[1]
PLATFORMS = REPO / "protocols" / "platforms"
BASE = f"""title: t
kind: five-axis-calibration
measurement: corners
platform: {PLATFORMS / 'paper-platform.yaml'}
validation: {{poses: 10}}
"""


def run(capsys, tmp_path: Path, text: str, *sets: str) -> tuple[int, str, Path]:
    proto = tmp_path / "p.yaml"
    proto.write_text(text)
    db = tmp_path / "s.sqlite"
    code = main(["run", str(proto), "--store", str(db), *sets, "--json"])
    out, err = capsys.readouterr()
    return code, out, db


def no_run_recorded(capsys, db: Path) -> bool:
    if not db.exists():
        return True
    main(["runs", "--store", str(db), "--json"])
    return json.loads(capsys.readouterr()[0]) == []


@pytest.mark.parametrize(
    ("extra", "sets", "message"),
    [
        ("identification: {poses: 3}\n", (), "too few poses"),
        ("identification: {poses: 30, c_range_deg: [10, 10]}\n", (), "rank-deficient"),
        ("identification: {poses: 20, a_range_deg: [-45, 45]}\n", (), "a_deg"),
        # the target held 300 mm away needs Z far beyond its travel: unreachable
        ("focus_point_mm: [0, 0, 300]\n", (), "z_mm"),
        ("identification: {fix: [E_NOPE]}\n", (), "unknown parameter"),
        ("platform: nowhere.yaml\n", (), "no such platform file"),
        ("identification: {poses_file: nowhere.csv}\n", (),
         "identification.poses_file: "),
    ],
)
def test_refused_before_motion(capsys, tmp_path, extra, sets, message):
    text = BASE if not extra.startswith("platform") else BASE.replace(
        f"platform: {PLATFORMS / 'paper-platform.yaml'}\n", "")
    code, out, db = run(capsys, tmp_path, text + extra, *sets)
    doc = json.loads(out)
    assert code == 2 and doc["exit_code"] == 2
    assert message in doc["error"], doc["error"]
    assert "\n" not in doc["error"].strip() or doc["error"].count("\n") < 3
    assert no_run_recorded(capsys, db)


def test_bad_platform_file_names_line_and_field(capsys, tmp_path):
    bad = tmp_path / "platform.yaml"
    bad.write_text("a_axis: {direction: [1, 0, 0]}\nc_axis: {direction: [0, 0, 1]}\n"
                   "T_Z_cam: {t_mm: [0, 0, 200]}\nT_C_target: {t_mm: [0, 0]}\n")
    code, out, _ = run(capsys, tmp_path, BASE.replace(str(PLATFORMS / "paper-platform.yaml"),
                                                      str(bad)))
    err = json.loads(out)["error"]
    assert code == 2 and f"{bad}:4: T_C_target.t_mm" in err


def test_calibrate_platform_without_motors_csv(capsys, tmp_path):
    code = main(["calibrate-platform", str(tmp_path), "--platform",
                 str(PLATFORMS / "paper-platform.yaml"), "--json"])
    doc = json.loads(capsys.readouterr()[0])
    assert code == 2 and "motors.csv: no such file" in doc["error"]
    code = main(["calibrate-platform", str(tmp_path / "absent"), "--platform",
                 str(PLATFORMS / "paper-platform.yaml"), "--json"])
    assert code == 2 and "no such folder" in json.loads(capsys.readouterr()[0])["error"]


def test_calibrate_platform_bad_motors_and_rank(capsys, tmp_path):
    (tmp_path / "motors.csv").write_text("image,x_mm,y_mm,z_mm,a_deg\nimg.png,0,0,0,0\n")
    code = main(["calibrate-platform", str(tmp_path), "--platform",
                 str(PLATFORMS / "paper-platform.yaml"), "--json"])
    assert code == 2 and "missing column(s) c_deg" in json.loads(capsys.readouterr()[0])["error"]
    rows = "\n".join(f"i{k}.png,0,0,0,{k},0" for k in range(10))
    (tmp_path / "motors.csv").write_text("image,x_mm,y_mm,z_mm,a_deg,c_deg\n" + rows + "\n")
    for k in range(10):
        (tmp_path / f"i{k}.png").write_bytes(b"")
    code = main(["calibrate-platform", str(tmp_path), "--platform",
                 str(PLATFORMS / "paper-platform.yaml"), "--json"])
    assert code == 2 and "rank-deficient" in json.loads(capsys.readouterr()[0])["error"]


def test_predict_pose_missing_motors(capsys, tmp_path):
    code = main(["predict-pose", str(PLATFORMS / "paper-platform.yaml"), "--motors",
                 str(tmp_path / "m.csv"), "--json"])
    assert code == 2 and "no such file" in json.loads(capsys.readouterr()[0])["error"]
