"""The camera/corners planar sensors that ``measurement: camera | corners`` uses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from seeprobe.devices.planar_camera import make_planar_sensor

PROTOCOLS = Path(__file__).resolve().parents[1] / "protocols"
NXT = {"driver": "synthetic", "image_size": [1920, 1080], "focal_px": 1500.0,
       "distance_mm": 1100.0, "noise_sigma": 2.0, "blur_sigma_px": 0.5, "map": "maps/nxt-a0.yaml"}


@pytest.mark.parametrize("mode", ["corners", "camera"])
def test_sensor_measures_true_pose(mode):
    sensor = make_planar_sensor(mode, NXT, PROTOCOLS)
    frames = sensor.measure((150.0, 342.9, 5.0), 2, np.random.default_rng(0))
    assert len(frames) == 2
    for f in frames:
        assert f["status"] == "ok" and f["reason"] is None
        assert abs(f["x_mm"] - 150.0) < 0.15 and abs(f["y_mm"] - 342.9) < 0.15
        assert abs(f["theta_deg"] - 5.0) < 0.05
        assert 0 < f["u_x_mm"] < 0.2
    doc = sensor.describe()
    assert doc["sensor"] == mode and doc["map"]["corner_marker_length_mm"] == 60.0


def test_sensor_is_reproducible_with_the_same_rng():
    sensor = make_planar_sensor("corners", NXT, PROTOCOLS)
    a = sensor.measure((400.0, 300.0, 0.0), 3, np.random.default_rng(5))
    b = sensor.measure((400.0, 300.0, 0.0), 3, np.random.default_rng(5))
    assert a == b


@pytest.mark.parametrize("mode", ["corners", "camera"])
def test_marker_outside_the_image_is_a_failed_frame(mode):
    sensor = make_planar_sensor(mode, NXT, PROTOCOLS)
    frames = sensor.measure((-400.0, 300.0, 0.0), 2, np.random.default_rng(0))
    assert [f["status"] for f in frames] == ["failed", "failed"]
    assert "outside the image" in frames[0]["reason"]


def test_youbot_block_with_one_marker():
    cam = {"driver": "synthetic", "image_size": [1920, 1080], "focal_px": 1400.0,
           "distance_mm": 900.0, "noise_sigma": 2.0, "map": "maps/youbot-table.yaml"}
    sensor = make_planar_sensor("corners", cam, PROTOCOLS)
    f = sensor.measure((250.0, 250.0, 45.0), 1, np.random.default_rng(0))[0]
    assert f["status"] == "ok" and abs(f["theta_deg"] - 45.0) < 0.1


@pytest.mark.parametrize(
    ("change", "match"),
    [({"map": None}, "camera.map"), ({"map": "maps/none.yaml"}, "camera.map: .*no such map"),
     ({"driver": "opencv"}, "camera.driver"), ({"calibration": "nope.yaml"}, "camera.calibration"),
     ({"distance_mm": 300.0}, "outside the")],
)
def test_bad_camera_sections(change, match):
    with pytest.raises(ValueError, match=match):
        make_planar_sensor("camera", NXT | change, PROTOCOLS)


def test_reported_uncertainty_matches_the_scatter():
    # Corners mode: 200 frames of one pose; the spread must be what u_* claims (the PnP
    # must reach its least-squares optimum, or x/y scatter several times more than u).
    sensor = make_planar_sensor("corners", NXT | {"noise_sigma": 4.0}, PROTOCOLS)
    frames = sensor.measure((450.0, 342.9, 10.0), 200, np.random.default_rng(2))
    values = np.array([[f["x_mm"], f["y_mm"], f["theta_deg"]] for f in frames])
    u = np.array([[f["u_x_mm"], f["u_y_mm"], f["u_theta_deg"]] for f in frames]).mean(axis=0)
    ratio = values.std(axis=0, ddof=1) / u
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
