"""ArUco map loading and tracking on synthetic renders of the NXT sheet."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from seeprobe.vision.aruco_map import MapTracker, load_map, refine_markers
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import (
    PlanarLayer,
    RenderEffects,
    aruco_marker_texture,
    look_at,
    overhead_camera_pose,
    render,
    robot_layers,
    sheet_layers,
    synthetic_camera,
    uniform_texture,
)

REPO = Path(__file__).resolve().parents[1]
NXT_MAP = REPO / "protocols" / "maps" / "nxt-a0.yaml"
YOUBOT_MAP = REPO / "protocols" / "maps" / "youbot-table.yaml"


@pytest.fixture(scope="module")
def scene():
    amap = load_map(NXT_MAP)
    cam = CameraModel.from_focal(1500.0, (1920, 1080), dist_coeffs=(-0.06, 0.03, 0.0005, 0, 0))
    T = overhead_camera_pose(amap, cam, 1100.0, (1.5, -1.0))
    sc = synthetic_camera(cam, 2)
    base = sc.paint(sheet_layers(amap, T), sc.blank_canvas())
    return amap, cam, T, sc, base


def _render(scene, pose, sigma=2.0, rng=None):
    amap, cam, T, sc, base = scene
    eff = RenderEffects(noise_sigma=sigma, blur_sigma_px=0.5)
    return sc.render(robot_layers(amap, T, pose), eff, rng or np.random.default_rng(0), base=base)


def _err(r, pose):
    return math.hypot(r.x_mm - pose[0], r.y_mm - pose[1]), abs(
        (r.theta_deg - pose[2] + 180) % 360 - 180)


def test_tracks_nxt_robot_with_parallax_correction(scene):
    amap, cam = scene[0], scene[1]
    tracker = MapTracker(amap, cam)
    rng = np.random.default_rng(3)
    for pose in [(300.0, 250.0, 15.0), (600.0, 420.0, -120.0)]:
        r = tracker.track(_render(scene, pose, 2.0, rng))
        assert r.ok, r.error
        pos, ang = _err(r, pose)
        assert pos < 0.1 and ang < 0.05
        assert r.method == "pnp-ray" and 0 < r.u_random[0] < 0.2 and 0 < r.u_random[2] < 0.1
        # combined = random with the systematic sources (print scale 0.1 %, height 1 mm)
        assert r.u_x_mm == pytest.approx(np.hypot(r.u_random[0], r.u_systematic[0]))
        assert r.u_systematic[0] == pytest.approx(1e-3 * pose[0], rel=0.3)


def test_without_calibration_raised_markers_are_not_ok(scene):
    """A homography cannot correct the 95 mm marker height: never ok with a mm error and a
    um uncertainty (it was x 120.06 +- 0.0019 mm for a robot at 150 mm)."""
    amap = scene[0]
    pose = (300.0, 250.0, 15.0)
    r = MapTracker(amap, None).track(_render(scene, pose))
    assert not r.ok and "parallax" in r.error and "--camera" in r.error


def test_edge_refinement_beats_detector_corners(scene):
    amap, cam, T = scene[0], scene[1], scene[2]
    img = _render(scene, (300.0, 250.0, 15.0), 2.0)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = det.detectMarkers(img)
    found = {int(i): c.reshape(4, 2) for c, i in zip(corners, ids.ravel(), strict=True)}
    raw, refined = [], []
    for mid in amap.corner_markers:
        truth = cam.project(amap.corner_object_points(mid), T)
        raw.append(found[mid] - truth)
        refined.append(refine_markers(img, [found[mid]], amap.marker_bits, cam)[0][0] - truth)
    rms = lambda e: float(np.sqrt(np.mean(np.square(e))))  # noqa: E731
    assert rms(refined) < 0.05 < rms(raw)


def test_hidden_marker_and_missing_corner_marker_are_reasons(scene):
    amap, cam, T, sc, base = scene
    tracker = MapTracker(amap, cam)
    pose = (300.0, 250.0, 15.0)
    only_plate = [layer for layer in robot_layers(amap, T, pose) if layer.name != "front marker"]
    r = tracker.track(sc.render(only_plate, RenderEffects(), None, base=base))
    assert not r.ok and "front marker 11" in r.error
    # Paint over corner marker 2 with white paper.
    cx, cy = amap.corner_markers[2]
    patch = PlanarLayer(uniform_texture((80, 80), 1.0, (cx - 40, cy - 40)), T)
    img = sc.render([patch, *robot_layers(amap, T, pose)], RenderEffects(), None, base=base)
    r = tracker.track(img)
    assert not r.ok and r.error == "corner marker 2 not found"


def test_blank_and_unreadable_images(tmp_path, scene):
    tracker = MapTracker(scene[0], scene[1])
    assert tracker.track(np.full((1080, 1920), 128, np.uint8)).error.startswith("blank")
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    r = tracker.track(bad)
    assert not r.ok and "cannot be read" in r.error and r.image == str(bad)
    small = np.random.default_rng(0).integers(0, 255, (480, 640), dtype=np.uint8)
    assert "calibration is for 1920x1080" in tracker.track(small).error


def test_one_marker_object_heading_from_marker_orientation():
    amap = load_map(YOUBOT_MAP)
    cam = CameraModel.from_focal(1400.0, (1920, 1080))
    T = overhead_camera_pose(amap, cam, 900.0, (1.0, 0.5))
    pose = (250.0, -250.0, -45.0)
    img = render(cam, sheet_layers(amap, T) + robot_layers(amap, T, pose),
                 RenderEffects(noise_sigma=2.0), rng=np.random.default_rng(1))
    r = MapTracker(amap, cam).track(img)
    assert r.ok, r.error
    pos, ang = _err(r, pose)
    assert pos < 0.1 and ang < 0.1


def test_marker_frame_convention_matches_map_frame():
    # A marker upright in a y-up plane: corner 0 top-left, i.e. (-L/2, +L/2).
    cam = CameraModel.from_focal(1200.0, (640, 480))
    T = look_at([0, 0, 500], [0, 0, 0])
    layers = [PlanarLayer(uniform_texture((200, 200), 1.0, (-100, -100)), T),
              PlanarLayer(aruco_marker_texture("DICT_4X4_50", 5, 50.0), T)]
    img = render(cam, layers)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = det.detectMarkers(img)
    top_left = cam.project(np.array([[-25.0, 25.0, 0.0]]), T)[0]
    assert np.linalg.norm(corners[0].reshape(4, 2)[0] - top_left) < 1.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("corner_markers: {0: [0, 0]}\ncorner_marker_length_mm: 60\n", "dictionary: missing"),
        ("dictionary: DICT_9X9_1\ncorner_markers: {0: [0, 0], 1: [1, 1]}\n"
         "corner_marker_length_mm: 60\n", "dictionary"),
        ("dictionary: DICT_4X4_50\ncorner_markers: {0: [0, 0], 1: [1]}\n"
         "corner_marker_length_mm: 60\n", r"corner_markers\.1"),
        ("dictionary: DICT_4X4_50\ncorner_markers: {0: [0, 0], 1: [1, 1]}\n"
         "corner_marker_length_mm: -5\n", "corner_marker_length_mm"),
        ("dictionary: DICT_4X4_50\ncorner_markers: {0: [0, 0], 1: [1, 1]}\n"
         "corner_marker_length_mm: 60\nrobot: {origin_marker: 0, marker_length_mm: 40}\n",
         "also a corner marker"),
        ("dictionary: DICT_4X4_50\ncorner_markers: {0: [0, 0], 1: [1, 1]}\n"
         "corner_marker_length_mm: 60\nrobot: {origin_marker: 3, marker_lenght_mm: 40}\n",
         "marker_lenght_mm: unknown"),
        ("dictionary: [\n", "not valid YAML"),
    ],
)
def test_bad_maps_name_file_and_field(tmp_path, text, match):
    path = tmp_path / "MAP.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_map(path)
    assert str(path) in str(info.value)


def _projected_corners(amap, cam, T, pose):
    """Exact corners {id: (4, 2) px} of the sheet and the robot at ``pose`` (no image)."""
    from seeprobe.vision.aruco_map import marker_corners_local

    out = {mid: cam.project(amap.corner_object_points(mid), T) for mid in amap.corner_markers}
    r = amap.robot
    th = math.radians(pose[2])
    Rz = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    ox, oy = Rz @ np.asarray(r.origin_offset_mm)
    centre0 = np.array(pose[:2]) - [ox, oy]
    centres = {r.origin_marker: centre0}
    if r.front_marker is not None:
        centres[r.front_marker] = centre0 + Rz @ np.asarray(r.front_offset)
    for mid, c in centres.items():
        xy = marker_corners_local(r.marker_length_mm) @ Rz.T + c
        out[mid] = cam.project(np.column_stack([xy, np.full(4, r.marker_height_mm)]), T)
    return out


def test_linear_systematic_part_matches_re_solving_the_whole_pipeline(scene):
    """The systematic part is first-order propagation (no re-solves per image): each
    intrinsic's column through the undistortion (implicit-function theorem), the sheet PnP
    and the rays must equal central differences that re-undistort, re-solve the PnP and
    re-intersect with a perturbed camera; likewise print scale and marker height."""
    from seeprobe.vision import aruco_map as am

    amap, cam0, T = scene[0], scene[1], scene[2]
    std = {"fx": 3.0, "fy": 2.5, "cx": 2.0, "cy": 1.5, "k1": 4e-3, "k2": 8e-3,
           "p1": 2e-4, "p2": 3e-4, "k3": 1e-2}
    cam = CameraModel(cam0.camera_matrix, cam0.dist_coeffs, cam0.image_size, std=std)
    pose = (640.0, 180.0, 35.0)
    corners = _projected_corners(amap, cam, T, pose)
    r = amap.robot
    sheet_px = np.vstack([corners[i] for i in amap.corner_markers])
    robot_px = np.vstack([corners[i] for i in r.ids])
    obj = np.vstack([amap.corner_object_points(i) for i in amap.corner_markers])

    def pipeline(camera, scale=1.0, height=r.marker_height_mm):
        sheet = am.sheet_pose(obj * scale, camera.undistort_points(sheet_px))
        return am.robot_on_plane(sheet, camera.undistort_points(robot_px), height, r).pose

    sheet_n, robot_n = cam.undistort_points(sheet_px), cam.undistort_points(robot_px)
    sheet = am.sheet_pose(obj, sheet_n)
    got = am.robot_on_plane(sheet, robot_n, r.marker_height_mm, r).pose
    np.testing.assert_allclose(got, pose, atol=1e-6)
    sens = am.pose_sensitivity(sheet, robot_n, r.marker_height_mm, r)
    names, _ = cam.intrinsics_covariance()
    G = (sens.to_sheet @ am.normalised_sensitivity(cam, sheet_n, names)
         + sens.to_robot @ am.normalised_sensitivity(cam, robot_n, names))
    where = {"fx": (0, 0), "fy": (1, 1), "cx": (0, 2), "cy": (1, 2)}
    for j, key in enumerate(names):
        h = std[key]
        moved = []
        for sign in (1, -1):
            K, d = cam.camera_matrix.copy(), cam.dist_coeffs.copy()
            if key in where:
                K[where[key]] += sign * h
            else:
                d[("k1", "k2", "p1", "p2", "k3").index(key)] += sign * h
            moved.append(pipeline(CameraModel(K, d, cam.image_size)))
        column = (moved[0] - moved[1]) / (2 * h)
        np.testing.assert_allclose(G[:, j], column, rtol=0.02, atol=1e-9 * h, err_msg=key)
    s = 1e-3
    np.testing.assert_allclose(sens.to_scale, (pipeline(cam, 1 + s) - pipeline(cam, 1 - s))
                               / (2 * s), rtol=0.01, atol=1e-6)
    np.testing.assert_allclose(sens.to_height, (pipeline(cam, height=r.marker_height_mm + 1)
                                                - pipeline(cam, height=r.marker_height_mm - 1))
                               / 2, rtol=0.01, atol=1e-9)
    declared = am.declared_corner_covariance(cam, np.vstack([sheet_n, robot_n]), 0.0)
    part = am.systematic_part(sens, cam, declared, amap.print_scale_std,
                              r.marker_height_std_mm, 0.0)
    assert len(part.sources) == 3 and all(u > 0 for u in part.u)


def test_tracker_keeps_no_per_image_state(scene):
    """Results pass between the steps as values: tracking an image leaves the tracker as
    it was (a worker can serve images in any order)."""
    amap, cam = scene[0], scene[1]
    tracker = MapTracker(amap, cam)
    before = dict(vars(tracker))
    r = tracker.track(_render(scene, (300.0, 250.0, 15.0)))
    assert r.ok and vars(tracker) == before


def test_the_examples_in_the_docstrings_hold():
    import doctest

    from seeprobe.vision import aruco_map

    result = doctest.testmod(aruco_map)
    assert result.attempted > 0 and result.failed == 0


def test_line_corner_covariance_matches_monte_carlo_line_fits():
    """Corners of a marker from four fitted edge lines: the correlated covariance that
    line_corner_covariances states is the scatter of 4000 simulated fits."""
    from seeprobe.vision.aruco_map import _lines_tls, line_corner_covariances

    rng = np.random.default_rng(5)
    quad = np.array([[-30.0, 32.0], [31.0, 30.0], [29.0, -31.0], [-32.0, -29.0]])
    scatter, margin, n = 0.2, 4.5, np.array([40, 55, 35, 60])
    draws = 4000
    nxt = np.roll(quad, -1, axis=0)
    fitted = []
    for side in range(4):
        a, b = quad[side], nxt[side]
        L = np.linalg.norm(b - a)
        u = (b - a) / L
        nrm = np.array([u[1], -u[0]])
        t = margin + np.linspace(0, 1, n[side]) * (L - 2 * margin)
        pts = a + t[:, None] * u + rng.normal(0, scatter, (draws, n[side], 1)) * nrm
        fitted.append(_lines_tls(pts, np.ones(pts.shape[:2])))
    normals = np.stack([f[0] for f in fitted], axis=1)  # (draws, 4, 2)
    offsets = np.stack([f[1] for f in fitted], axis=1)  # (draws, 4)
    corners = []
    for c in range(4):  # corner c = intersection of sides c - 1 and c
        A = np.stack([normals[:, c - 1], normals[:, c]], axis=1)
        corners.append(np.linalg.solve(A, np.stack([offsets[:, c - 1], offsets[:, c]],
                                                   axis=1)[..., None])[..., 0])
    sample = np.concatenate(corners, axis=1)  # (draws, 8)
    np.testing.assert_allclose(sample.mean(axis=0), quad.ravel(), atol=0.02)
    stated = line_corner_covariances(quad[None], np.array([scatter]), n[None], margin)[0]
    seen = np.cov(sample, rowvar=False)
    np.testing.assert_allclose(np.diag(seen) / np.diag(stated), 1.0, atol=0.12)
    assert np.linalg.norm(seen - stated) < 0.1 * np.linalg.norm(stated)


def test_step_results_are_nan_filled_when_degenerate_and_json_at_the_edge(scene):
    import json

    from seeprobe.vision import aruco_map as am

    amap = scene[0]
    obj = np.vstack([amap.corner_object_points(i) for i in amap.corner_markers])
    sheet = am.sheet_pose(obj, np.zeros((len(obj), 2)))  # every corner on one pixel
    assert not sheet.ok and np.isnan(sheet.t_mm).all() and np.isnan(sheet.rms)
    doc = json.loads(json.dumps(sheet.to_dict(), allow_nan=False))
    assert doc["rms"] is None and doc["t_mm"] == [None, None, None]
    plane = am.robot_on_plane(sheet, np.zeros((8, 2)), 95.0, amap.robot)
    assert not plane.ok and np.isnan(plane.pose).all()


#: ``MapTracker.track`` on the first frames of benchmarks/aruco_tracking.py (rng 2019;
#: sigma 2, 2, then one sigma-4 frame drawn next), as the tracker gave them before its
#: speed work (commit 1f7adb7): x, y, theta, u_random (x, y, theta), u_systematic
#: (x, y, theta), sheet_rms_px.
_PINNED_TRACKS = [
    (2.0, [265.36622662130793, 322.5668228764546, -57.48983930161927, 0.002533643177419322,
           0.0023500757404756015, 0.0019356922440110277, 0.31236588025630296,
           0.3235072977194858, 0.0038487784731365813, 0.013460255557316081]),
    (2.0, [324.7124410693583, 348.5682538376585, 8.064044923343886, 0.0025391507578955653,
           0.0022573276706016215, 0.0017844605136247286, 0.338898655158885,
           0.3535196579882869, 0.0038800578192494306, 0.01615991512863019]),
    (4.0, [713.2566595633689, 461.5892903996328, 44.75166980085805, 0.004743652717734079,
           0.004419076512632949, 0.0032973676411233474, 0.78035838749044,
           0.49768308478433865, 0.003914213683871767, 0.021534433736696966]),
]


def test_speed_work_keeps_the_benchmark_tracks_and_u():
    """Speed changes must preserve results: poses and u on the benchmark's frames equal
    the values from before them to 1e-7 (relative). Bit-identical here (1e-12 held on
    the venv that pinned them), but the PnP's stopping rule and the central differences
    of the sensitivities turn a 1e-16 change in a corner into ~1e-9 in u, and another
    BLAS or OpenCV SIMD path renders and sums at that level; any change of method moves
    them by far more than 1e-7."""
    import importlib.util

    # the benchmark's own scene (loaded by path: benchmarks/ is no package)
    spec = importlib.util.spec_from_file_location("aruco_tracking_benchmark",
                                                  REPO / "benchmarks" / "aruco_tracking.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    amap, cam, T, sc, base = bench.nxt_scene()
    tracker = MapTracker(amap, cam)
    rng = np.random.default_rng(2019)
    for sigma, pinned in _PINNED_TRACKS:
        pose = (rng.uniform(180, 770), rng.uniform(170, 515), rng.uniform(-180, 180))
        eff = RenderEffects(noise_sigma=sigma, blur_sigma_px=0.5, shadow_strength=0.2)
        r = tracker.track(sc.render(robot_layers(amap, T, pose), eff, rng, base=base))
        assert r.ok, r.error
        got = [r.x_mm, r.y_mm, r.theta_deg, *r.u_random, *r.u_systematic, r.sheet_rms_px]
        np.testing.assert_allclose(got, pinned, rtol=1e-7, atol=0)
