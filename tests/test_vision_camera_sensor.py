"""The camera/corners planar sensors that ``measurement: camera | corners`` uses."""

from __future__ import annotations

import math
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


def _calibrated_nxt(tmp_path: Path) -> dict:
    """The NXT camera section with a CAMERA.yaml stating a full intrinsics covariance
    (correlated fx/fy, k1/k2, cx/p1), beside a copy of the NXT map (default tolerances:
    print scale 0.1 %, marker height 1 mm)."""
    import shutil

    from seeprobe.vision.camera_model import CameraModel, save_camera

    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")
    sd = np.array([4.0, 4.0, 3.0, 3.0, 0.004, 0.01, 0.0003, 0.0003])
    corr = np.eye(8)
    for i, j, r in ((0, 1, 0.9), (4, 5, -0.8), (2, 6, 0.5)):
        corr[i, j] = corr[j, i] = r
    K = CameraModel.from_focal(1500.0, (1920, 1080)).camera_matrix
    save_camera(CameraModel(K, [-0.06, 0.03, 0, 0, 0], (1920, 1080),
                            covariance=corr * np.outer(sd, sd), covariance_parameters=names),
                tmp_path / "camera.yaml")
    shutil.copy(PROTOCOLS / "maps" / "nxt-a0.yaml", tmp_path / "nxt.yaml")
    return {"driver": "synthetic", "calibration": "camera.yaml", "distance_mm": 1100.0,
            "noise_sigma": 2.0, "map": "nxt.yaml"}


def test_a_run_renders_with_one_true_rig_drawn_from_its_seed(tmp_path):
    """The rig's true errors come from the run seed alone (every worker builds the same
    one), differ between seeds, and are recorded in the sensor's description."""
    sec = _calibrated_nxt(tmp_path)
    a, b = (make_planar_sensor("corners", sec, tmp_path, rig_seed=s) for s in (11, 11))
    other = make_planar_sensor("corners", sec, tmp_path, rig_seed=12)
    assert a.describe() == b.describe() != other.describe()
    rig = a.describe()["rig_errors"]
    assert set(rig["intrinsics_true_minus_declared"]) == {"fx", "fy", "cx", "cy", "k1", "k2",
                                                          "p1", "p2"}
    assert rig["print_scale_error"] != 0 and rig["marker_height_error_mm"] != 0
    assert not np.allclose(a.true_camera.camera_matrix, a.camera.camera_matrix)
    assert a.tracker.camera is a.camera  # measured with the declared camera
    pose = (400.0, 300.0, 20.0)
    assert a.measure(pose, 2, np.random.default_rng(1)) == b.measure(pose, 2,
                                                                     np.random.default_rng(1))
    exact = make_planar_sensor("corners", sec, tmp_path)
    assert exact.describe()["rig_errors"] is None and exact.true_camera is exact.camera


def test_stated_u_of_planar_runs_covers_the_rig_errors_they_contain(tmp_path):
    """300 corners-mode runs, each its own rig (true camera from the declared covariance,
    print scale, marker height, corner bias), one frame each: the error against the
    simulated truth over the stored sqrt(u_^2 + us_^2). Within 2u in 90-99 % and median
    |e|/u 0.5-0.9 overall, rms |e|/u 0.7-1.4 per component: a u 2x too large (median
    0.34, within 2u ~100 %) or too small (median 1.35, 68 %) fails. The tracker before this
    round counted the wrong camera's sheet residuals again as random noise: theta rms 0.28,
    median 0.41; a rig without the declared errors (the sensor before): rms 0.005 in x."""
    from seeprobe.devices.planar_camera import CameraPlanarSensor

    sec = _calibrated_nxt(tmp_path)
    first = make_planar_sensor("corners", sec, tmp_path, rig_seed=0)
    rng = np.random.default_rng(3)
    cols = ("x_mm", "y_mm", "theta_deg")
    z = []
    for seed in range(300):
        sensor = first if seed == 0 else CameraPlanarSensor(
            "corners", first.map, first.camera, 1100.0, 2.0, rig_seed=seed)
        pose = (rng.uniform(150, 800), rng.uniform(150, 540), rng.uniform(-180, 180))
        f = sensor.measure(pose, 1, rng)[0]
        e = np.array([f["x_mm"] - pose[0], f["y_mm"] - pose[1],
                      (f["theta_deg"] - pose[2] + 180) % 360 - 180])
        z.append(e / np.array([math.hypot(f["u_" + c], f["us_" + c]) for c in cols]))
    z = np.abs(np.array(z))
    assert 0.90 <= np.mean(z <= 2) <= 0.99, np.mean(z <= 2, axis=0)
    assert 0.5 <= np.median(z) <= 0.9, np.median(z, axis=0)
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((rms >= 0.7) & (rms <= 1.4)), rms


def test_residual_factor_takes_undeclared_noise_not_a_declared_camera_error():
    """The sheet residuals scale the random corner covariance up only by what the declared
    systematic covariance does not explain: with a large declared part in the residuals the
    factor stays ~1; an undeclared 3x noise (a warped sheet) gives ~9 either way."""
    from seeprobe.vision.aruco_map import residual_noise_factor

    rng = np.random.default_rng(4)
    n2 = 32
    J = rng.normal(size=(n2, 6))
    C0 = np.diag(rng.uniform(0.5, 2.0, n2))
    B = rng.normal(size=(n2, 4))
    Cd = 50 * B @ B.T  # a declared source 50x the noise, in 4 directions
    for scale, expect in ((1.0, 1.0), (9.0, 9.0)):
        f = []
        for _ in range(200):
            r = rng.multivariate_normal(np.zeros(n2), scale * C0 + Cd)
            r -= J @ np.linalg.lstsq(J, r, rcond=None)[0]  # what a least-squares fit leaves
            f.append(residual_noise_factor(r, J, C0, Cd, 1.0))
        assert abs(np.median(f) / expect - 1) < 0.2, (scale, np.median(f))


def test_a_camera_file_without_a_size_keeps_its_stated_uncertainty(tmp_path):
    """The protocol's image size fills in; the file's full covariance (the us_ columns) is
    not dropped (it was, while its std survived)."""
    from seeprobe.devices.planar_camera import _camera_model
    from seeprobe.vision.camera_model import load_camera

    (tmp_path / "cam.yaml").write_text(
        "camera_matrix: [[2400.0, 0.0, 639.5], [0.0, 2400.0, 511.5], [0.0, 0.0, 1.0]]\n"
        "dist_coeffs: [-0.05, 0.02, 0.0, 0.0, 0.0]\n"
        "covariance: [[5.76, 4.0, 0.0], [4.0, 5.76, 0.0], [0.0, 0.0, 4.0]]\n"
        "covariance_parameters: [fx, fy, cx]\n")
    model = _camera_model({"calibration": "cam.yaml", "image_size": [1280, 1024]}, tmp_path)
    names, C = model.intrinsics_covariance()
    assert model.image_size == (1280, 1024) and tuple(names) == ("fx", "fy", "cx")
    np.testing.assert_array_equal(C, load_camera(tmp_path / "cam.yaml").intrinsics_covariance()[1])
    assert C[0, 1] == 4.0  # the correlation, not independent std
