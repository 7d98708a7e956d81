"""Stated uncertainties checked by coverage against simulated truth (#12).

Vectorised and small; the big sweeps are in benchmarks/stats_coverage.py.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from seeprobe.stats.analysis import analyze_table
from seeprobe.stats.metrics import gum_uncertainty
from seeprobe.stats.table import validate_table
from seeprobe.stats.tests import bonett_d


@pytest.mark.parametrize("n", [10, 30])
def test_mean_plus_minus_U_covers_the_true_mean_95_percent(n):
    """Pure measurement noise with u_x_mm equal to it: U must cover the true mean in
    92.5-97.5 % of 1000 groups (counting u_ again as type B gave 100 %, U 3-5x too large)."""
    rng = np.random.default_rng(n)
    sigma, true = 0.4, 12.0
    x = true + sigma * rng.standard_normal((1000, n))
    hits, ratio = [], []
    for row in x:
        r = gum_uncertainty(row, np.full(n, sigma), unit="mm")
        hits.append(abs(r.value - true) <= r.U)
        ratio.append(r.u / (sigma / np.sqrt(n)))
    assert 0.925 <= np.mean(hits) <= 0.975
    assert np.median(ratio) == pytest.approx(1.0, abs=0.1)


def test_analyze_uses_us_columns_as_systematic_and_not_u():
    """A us_ column (common to the run) is the only type-B term; u_ is a diagnostic."""
    rng = np.random.default_rng(3)
    rows = [{"condition": "a", "trial": i + 1, "sample": "end", "x_mm": 5 + 0.1 * v,
             "u_x_mm": 0.1, "us_x_mm": 0.05} for i, v in enumerate(rng.standard_normal(12))]
    d = analyze_table(pd.DataFrame(rows), outliers="none", metrics=["uncertainty"]).to_dict()
    unc = d["conditions"]["a"]["uncertainty"]["x_mm"]
    assert [r["type"] for r in unc["budget"]] == ["A", "B"]
    assert unc["budget"][1]["u"] == pytest.approx(0.05)
    assert unc["u_c"] == pytest.approx(np.hypot(unc["budget"][0]["u"], 0.05))
    assert unc["instrument_u_rms"] == pytest.approx(0.1)


def test_frame_mean_u_is_rms_over_sqrt_n_and_us_stays():
    frames = pd.DataFrame([{"condition": "a", "trial": 1, "sample": "s", "frame": f,
                            "x_mm": 1.0 + 0.01 * f, "u_x_mm": 0.2, "us_x_mm": 0.03}
                           for f in range(16)])
    df, spec = validate_table(frames)
    assert df["u_x_mm"].iloc[0] == pytest.approx(0.2 / 4)
    assert df["us_x_mm"].iloc[0] == pytest.approx(0.03)
    assert spec.systematic_u == {"x_mm": "us_x_mm"}


def test_bonett_ci_covers_at_level_one_minus_alpha_with_unequal_variances():
    """Unequal variances and sizes (where the pooled-SD Hedges CI covered 70-80 %): the
    effect-size CI at 90 % covers the true delta in 87-93 % of 1500 draws."""
    rng = np.random.default_rng(8)
    na, nb, sa, sb, delta = 10, 30, 1.0, 3.0, 0.5
    mu_a = delta * np.sqrt((sa**2 + sb**2) / 2)
    hits = 0
    for _ in range(1500):
        r = bonett_d(rng.normal(mu_a, sa, na), rng.normal(0, sb, nb), level=0.90)
        hits += r.ci_low <= delta <= r.ci_high
    assert r.level == 0.90
    assert 0.87 <= hits / 1500 <= 0.93


def test_rotations_near_180_deg_are_averaged_as_rotations():
    """Rotation vectors about 179 deg flip sign between samples; the per-angle mean of the
    components is meaningless there, the mean rotation is not."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    R_true = Rotation.from_rotvec([0, 0, np.radians(179.5)])
    R = Rotation.from_rotvec(np.radians(0.3) * rng.standard_normal((40, 3))) * R_true
    rv = R.as_rotvec(degrees=True)
    t = pd.DataFrame({"condition": "a", "trial": np.arange(1, 41), "sample": "s",
                      "t_x_mm": rng.normal(size=40), "t_y_mm": rng.normal(size=40),
                      "t_z_mm": rng.normal(size=40),
                      "rx_deg": rv[:, 0], "ry_deg": rv[:, 1], "rz_deg": rv[:, 2]})
    g = analyze_table(t, outliers="none", metrics=["uncertainty", "iso9283"]).to_dict()
    g = g["conditions"]["a"]
    mean = Rotation.from_rotvec([g["mean"][c] for c in ("rx_deg", "ry_deg", "rz_deg")],
                                degrees=True)
    assert np.degrees((mean.inv() * R_true).magnitude()) < 0.3
    for c in ("rx_deg", "ry_deg", "rz_deg"):
        assert g["std"][c] == pytest.approx(0.3, rel=0.3)  # the scatter, not the flips
        assert g["uncertainty"][c]["u"] == pytest.approx(0.3 / np.sqrt(40), rel=0.3)
    assert g["iso9283"]["barycentre"].keys() == {"t_x_mm", "t_y_mm", "t_z_mm"}


def test_pose_u_covers_the_error_of_a_camera_off_by_its_stated_std():
    """The camera file's intrinsics are off by a draw from the std it states: the stated
    u_t_mm (random + propagated intrinsics) must hold the true translation within 2u in
    >= 85 % of 1200 components, median |error|/u in 0.5-0.85 (Gaussian: 0.67). The random
    part alone (the old u) covered ~5 %; a u 2x too large or too small fails the median."""
    from scipy.spatial.transform import Rotation

    from seeprobe.vision.boards import parse_board
    from seeprobe.vision.camera_model import STD_KEYS, CameraModel
    from seeprobe.vision.target_pose import pose_from_corners

    board = parse_board("checkerboard:9x6:25")
    std = {"fx": 3.8, "fy": 3.8, "cx": 2.5, "cy": 2.5, "k1": 0.008, "k2": 0.02, "p1": 4e-4,
           "p2": 4e-4, "k3": 0.0}
    K, d = np.array([[880.0, 0, 320], [0, 880, 240], [0, 0, 1]]), np.array([-0.1, 0.05, 0, 0, 0])
    true_cam = CameraModel(K, d, (640, 480))
    rng = np.random.default_rng(21)
    X = board.object_points()
    ratio = []
    for _ in range(400):
        s = np.array([std[k] for k in STD_KEYS]) * rng.standard_normal(9)
        Kf = K + np.array([[s[0], 0, s[2]], [0, s[1], s[3]], [0, 0, 0]])
        cam = CameraModel(Kf, d + s[4:], (640, 480), std=std)
        R = Rotation.from_rotvec(rng.normal(0, 0.3, 3)).as_matrix()
        t = np.array([rng.uniform(-60, 60), rng.uniform(-40, 40), rng.uniform(550, 800)])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t - R @ board.centre_mm
        px = true_cam.project(X, T) + rng.normal(0, 0.1, (len(X), 2))
        p = pose_from_corners(px, cam, board, prior=(R, T[:3, 3]))
        ratio.append(np.abs(p.t_mm - T[:3, 3]) / p.u_t_mm)
    ratio = np.concatenate(ratio)
    assert np.mean(ratio <= 2) >= 0.85
    assert 0.5 <= np.median(ratio) <= 0.85


def test_camera_file_covariance_round_trip_and_fixed_parameters(tmp_path):
    from seeprobe.vision.camera_model import CameraModel, load_camera, save_camera

    C = np.array([[4.0, 3.0], [3.0, 4.0]])
    cam = CameraModel(np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]), np.zeros(5),
                      (640, 480), std={"fx": 2.0, "fy": 2.0, "k3": 0.0}, covariance=C,
                      covariance_parameters=("fx", "fy"))
    back = load_camera(save_camera(cam, tmp_path / "CAMERA.yaml"))
    names, C2 = back.intrinsics_covariance()
    assert names == ("fx", "fy") and np.allclose(C2, C)
    # without a covariance: the std as independent terms, 0 = fixed (left out)
    plain = CameraModel(cam.camera_matrix, cam.dist_coeffs, cam.image_size,
                        std={"fx": 2.0, "cx": 0.0, "k1": 0.01})
    names, C3 = plain.intrinsics_covariance()
    assert names == ("fx", "k1") and np.allclose(np.diag(C3), [4.0, 1e-4])
    bad = tmp_path / "bad.yaml"
    bad.write_text((tmp_path / "CAMERA.yaml").read_text().replace("[fx, fy]", "[fx, fz]"))
    with pytest.raises(ValueError, match="bad.yaml: covariance_parameters: 'fz'"):
        load_camera(bad)
