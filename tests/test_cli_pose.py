"""``seeprobe pose``: JSON per image, priors, failures as results, bad input as exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from conftest import SHARED

from seeprobe.cli.app import main
from seeprobe.vision.boards import parse_board
from seeprobe.vision.camera_model import CameraModel, save_camera

BOARD = "checkerboard:7x7:25"


@pytest.fixture(scope="module")
def webcam_camera(tmp_path_factory) -> Path:
    """CAMERA.yaml of the webcam, calibrated once from 10 of its own views (OpenCV)."""
    webcam_dir = SHARED / "data/webcam-checkerboard-7x7"
    if not webcam_dir.is_dir():
        pytest.skip(f"real data folder {webcam_dir} is absent")
    objp = parse_board(BOARD).object_points().astype(np.float32)
    corners = []
    for path in sorted(webcam_dir.glob("*.jpg"))[::2]:
        g = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, c = cv2.findChessboardCornersSB(g, (7, 7), flags=cv2.CALIB_CB_ACCURACY)
        assert found
        corners.append(c)
    rms, K, d, _, _ = cv2.calibrateCamera([objp] * len(corners), corners, (640, 480), None, None)
    return save_camera(CameraModel(K, d.ravel()[:5], (640, 480), rms_px=rms),
                       tmp_path_factory.mktemp("cam") / "camera.yaml")


def run(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr().out
    return code, (json.loads(out) if "--json" in args and out.strip() else out)


def test_pose_json_per_image_with_failures_as_results(capsys, tmp_path, webcam_dir, webcam_camera):
    views = sorted(webcam_dir.glob("*.jpg"))[:2]
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 200, np.uint8))
    code, doc = run(capsys, "pose", *map(str, views), str(blank), "--camera", str(webcam_camera),
                    "--target", BOARD, "--json")
    assert code == 0
    assert isinstance(doc, list) and len(doc) == 3
    for entry, path in zip(doc[:2], views, strict=True):
        assert entry["image"] == str(path)
        assert entry["ok"] is True and entry["error"] is None
        assert entry["labelling"] == "ambiguous"
        assert np.asarray(entry["R"]).shape == (3, 3)
        assert 300 < entry["t_mm"][2] < 1500
        assert len(entry["corners_px"]) == 49
        assert entry["reprojection_rms_px"] < 2
    assert doc[2]["ok"] is False and "blank" in doc[2]["error"]
    # both detectors agree on the real views
    code, doc_cv = run(capsys, "pose", *map(str, views), "--camera", str(webcam_camera),
                       "--target", BOARD, "--detector", "opencv", "--json")
    assert code == 0
    for a, b in zip(doc[:2], doc_cv, strict=True):
        # same labelling convention, so the same pose to a fraction of the webcam's precision
        assert np.linalg.norm(np.subtract(a["t_mm"], b["t_mm"])) < 0.01 * b["t_mm"][2]


def test_prior_from_an_earlier_output_picks_the_labelling(capsys, tmp_path, webcam_dir,
                                                          webcam_camera):
    view = sorted(webcam_dir.glob("*.jpg"))[0]
    code, doc = run(capsys, "pose", str(view), "--camera", str(webcam_camera), "--target", BOARD,
                    "--json")
    first = doc[0]
    # the board turned a quarter: a prior of that labelling must be honoured
    R = np.asarray(first["R"]) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    prior = tmp_path / "prior.yaml"
    prior.write_text(yaml.safe_dump({"R": R.tolist(), "t_mm": first["t_mm"]}))
    code, doc = run(capsys, "pose", str(view), "--camera", str(webcam_camera), "--target", BOARD,
                    "--prior", str(prior), "--json")
    assert code == 0 and doc[0]["labelling"] == "prior"
    assert np.allclose(doc[0]["R"], R, atol=0.05)
    # an earlier JSON output works as a list of priors too
    earlier = tmp_path / "earlier.json"
    earlier.write_text(json.dumps([first]))
    code, doc = run(capsys, "pose", str(view), "--camera", str(webcam_camera), "--target", BOARD,
                    "--prior", str(earlier), "--json")
    assert code == 0 and doc[0]["labelling"] == "prior"
    assert np.allclose(doc[0]["R"], first["R"], atol=1e-6)
    # human output: a table on stdout
    code, out = run(capsys, "pose", str(view), "--camera", str(webcam_camera), "--target", BOARD)
    assert code == 0 and view.name[:8] in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--target", "checkerboard:7:25"], "COLSxROWS"),
        (["--target", "checkerboard:7x7:25", "--detector", "magic"], "--detector"),
        (["--target", "checkerboard:7x7:25", "--prior", "PRIOR_BAD_YAML"], "not valid YAML"),
        (["--target", "checkerboard:7x7:25", "--prior", "PRIOR_BAD_R"], "R"),
        (["--target", "checkerboard:7x7:25", "--prior", "PRIOR_TWO"], "2 priors for 1 images"),
        (["--target", "checkerboard:7x7:25", "--prior", "missing.yaml"], "no such prior file"),
    ],
)
def test_bad_input_exits_2(capsys, tmp_path, webcam_dir, webcam_camera, args, message):
    (tmp_path / "PRIOR_BAD_YAML").write_text("R: [[1, 0, 0]\n t_mm: [")
    (tmp_path / "PRIOR_BAD_R").write_text(yaml.safe_dump({"R": [[1, 0], [0, 1]], "t_mm": [0, 0, 1]}))
    good = {"R": np.eye(3).tolist(), "t_mm": [0, 0, 500]}
    (tmp_path / "PRIOR_TWO").write_text(yaml.safe_dump([good, good]))
    args = [str(tmp_path / a) if a.startswith("PRIOR_") or a == "missing.yaml" else a for a in args]
    view = sorted(webcam_dir.glob("*.jpg"))[0]
    code, doc = run(capsys, "pose", str(view), "--camera", str(webcam_camera), *args, "--json")
    assert code == 2
    assert doc["exit_code"] == 2 and message in doc["error"]


def test_missing_image_or_camera_exits_2(capsys, tmp_path, webcam_camera):
    code, doc = run(capsys, "pose", str(tmp_path / "nope.png"), "--camera", str(webcam_camera),
                    "--target", BOARD, "--json")
    assert code == 2 and "nope.png" in doc["error"]
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), np.zeros((480, 640), np.uint8))
    code, doc = run(capsys, "pose", str(img), "--camera", str(tmp_path / "cam.yaml"),
                    "--target", BOARD, "--json")
    assert code == 2 and "cam.yaml" in doc["error"]
    not_image = tmp_path / "b.png"
    not_image.write_text("hello")
    code, doc = run(capsys, "pose", str(not_image), "--camera", str(webcam_camera),
                    "--target", BOARD, "--json")
    assert code == 2 and "cannot be read as an image" in doc["error"]
