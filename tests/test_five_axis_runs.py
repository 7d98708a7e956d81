"""Five-axis runs end to end through the CLI (corner mode, fast): calibration, coverage over
10 hidden platforms, distance checks, repeatability, image mode with parallel workers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from seeprobe.cli import main

REPO = Path(__file__).resolve().parents[1]
CAL = str(REPO / "protocols" / "five-axis-calibration.yaml")
REP = str(REPO / "protocols" / "five-axis-repeats.yaml")
DIST = str(REPO / "protocols" / "single-axis-distance.yaml")
FAST = ["--set", "measurement=corners", "--set", "device.unmodelled_errors=false"]


def cli(capsys, *args: str) -> tuple[int, dict | list | None, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out.strip() else None), err


def run_and_analyze(capsys, db: Path, protocol: str, *sets: str) -> dict:
    code, doc, err = cli(capsys, "run", protocol, "--store", str(db), *sets, "--json")
    assert code == 0, err
    assert doc["status"] == "completed"
    code, analysis, err = cli(capsys, "analyze", doc["run_id"], "--store", str(db), "--json")
    assert code == 0, err
    return analysis


def test_calibration_run_document(capsys, tmp_path):
    doc = run_and_analyze(capsys, tmp_path / "s.sqlite", CAL, *FAST,
                          "--set", "identification.poses=30", "--set", "validation.poses=40")
    cal = doc["calibration"]
    names = [p["name"] for p in cal["parameters"]]
    assert cal["method"] == "refined-camera"  # the camera file states std: refined by default
    assert len(names) == 25 + 9 + 1 and "E_B0A_deg" in names and "T_Z_cam.t_z_mm" in names
    assert {"camera.fx_px", "camera.k1_1", "target.scale_ppm"} <= set(names)
    assert cal["two_step"]["parameters"][0]["name"] == "E_Y0A_mm"
    # the PnP covariance is per coordinate: the exact model's reduced chi-square is about 1
    assert 0.75 < cal["two_step"]["identification"]["sigma0_squared"] < 1.3
    assert 0.75 < cal["identification"]["sigma0_squared"] < 1.3
    assert cal["warnings"] == [] and cal["camera_refinement"]["separability"]["k1"]["separable"]
    by = {p["name"]: p for p in cal["parameters"]}
    assert by["T_Z_cam.t_z_mm"]["nominal"] == 200.0
    assert {by[n]["status"] for n in ("E_Y0A_mm", "E_Z0A_mm", "E_X0C_mm", "E_A0A_deg",
                                      "E_C0C_deg")} == {"merged"}
    assert all("true" in p and {"nominal", "identified", "std", "status"} <= set(p)
               for p in cal["parameters"])
    assert cal["rank"] == 20 and cal["condition_number"] > 1
    v = cal["validation"]
    assert v["n_poses"] == 40
    assert v["position_error_um"]["before"]["mean"] > 30 > v["position_error_um"]["after"]["mean"]
    assert v["reduction_pct"]["position"] > 85 and v["reduction_pct"]["orientation"] > 85
    assert v["paper"]["position_error_um"]["before"]["mean"] == 108.70
    # exact model and camera: the platform against the truth is as good as camera-relative
    vt, place = cal["validation_true"], cal["camera_placement"]
    assert vt["n_poses"] == 40 and vt["position_error_um"]["mean"] < 3.0
    assert vt["orientation_error_deg"]["mean"] < 0.003
    assert place["rotation_mrad"] < 0.1 and place["offset_um"] < 30


def test_camera_file_off_by_one_std_refined_with_the_geometry(capsys, tmp_path):
    """The issue's camera file (fx, fy +0.1 %, cx +2 px, cy -1.5 px, k1 +0.02): the two-step
    method's platform error grows, the refined camera recovers it and the true intrinsics."""
    off = {"fx": 2.4, "fy": 2.4, "cx": 2.0, "cy": -1.5, "k1": 0.02}
    sets = [x for k, v in off.items()
            for x in ("--set", f"camera.calibration_error.offsets.{k}={v}")]
    doc = run_and_analyze(capsys, tmp_path / "c.sqlite", CAL, "--set", "measurement=corners",
                          *sets, "--set", "identification.poses=30",
                          "--set", "validation.poses=30")
    cal = doc["calibration"]
    two = cal["two_step"]
    assert two["validation_true"]["orientation_error_deg"]["mean"] > 0.005
    assert two["camera_placement"]["offset_um"] > 100  # the camera frame moved, unseen
    assert cal["validation_true"]["orientation_error_deg"]["mean"] < 0.003
    assert cal["validation_true"]["position_error_um"]["mean"] < 2.5
    by = {p["name"]: p for p in cal["parameters"]}
    for name in ("camera.fx_px", "camera.cx_px", "camera.k1_1"):
        p = by[name]
        assert abs(p["identified"] - p["true"]) < 3 * p["std"] < abs(p["nominal"] - p["true"]), p


def test_hidden_platforms_identified_within_their_std(capsys, tmp_path):
    """Over 4 seeds (10 in benchmarks/five_axis_coverage.py): >= 90 % of the identified
    parameters within 2 std (a std half the true error would give ~68 %), all within 4 std,
    and the RMS of error/std near 1 (0.97 here; a std twice too large gives 0.48)."""
    z = []
    for seed in range(4):
        doc = run_and_analyze(capsys, tmp_path / "cov.sqlite", CAL, *FAST, "--seed", str(seed),
                              "--set", "validation.poses=0")  # the protocol's 50 poses
        for p in doc["calibration"]["parameters"]:
            if p["status"] == "identified":
                z.append((p["identified"] - p["true"]) / p["std"])
    z = np.abs(np.array(z))
    # the geometry and the five intrinsics the camera file states std for (the target's print
    # scale is held by its prior: no pose set separates it from depth and focal length)
    assert z.size == 4 * (20 + 5)
    assert np.mean(z <= 2.0) >= 0.90, np.sort(z)[-10:]
    assert np.all(z <= 4.0), z.max()
    assert 0.6 <= np.sqrt(np.mean(z**2)) <= 1.5, np.sqrt(np.mean(z**2))  # a 2x overstated std fails


def test_other_seeds_draw_other_platforms(capsys, tmp_path):
    a = run_and_analyze(capsys, tmp_path / "a.sqlite", CAL, *FAST, "--seed", "1",
                        "--set", "identification.poses=12", "--set", "validation.poses=0")
    b = run_and_analyze(capsys, tmp_path / "a.sqlite", CAL, *FAST, "--seed", "2",
                        "--set", "identification.poses=12", "--set", "validation.poses=0")
    ta = [p["true"] for p in a["calibration"]["parameters"]]
    tb = [p["true"] for p in b["calibration"]["parameters"]]
    assert ta != tb


def test_distance_checks_x_y(capsys, tmp_path):
    doc = run_and_analyze(capsys, tmp_path / "d.sqlite", DIST, "--set", "measurement=corners")
    d = doc["distance_check"]
    assert set(d) == {"X", "Y", "Z"}
    for axis in ("X", "Y"):
        assert len(d[axis]["d_e_um"]) == 10
        assert d[axis]["max_abs_um"] <= 5.0, d[axis]  # the paper's bound
        assert d[axis]["vision_max_abs_um"] <= 2.0, d[axis]  # vision's own share
        # d_e = vision error + what the encoders miss (periodic error, encoder noise)
        np.testing.assert_allclose(d[axis]["d_e_um"], np.add(d[axis]["vision_error_um"],
                                                             d[axis]["axis_error_um"]))
        assert np.allclose(d[axis]["d_a_mm"], 1.0, atol=0.005)
    # vision sees depth worse than lateral motion
    assert d["Z"]["mean_abs_um"] > d["X"]["mean_abs_um"]


def test_repeatability_iso9283_and_iso230_2(capsys, tmp_path):
    doc = run_and_analyze(capsys, tmp_path / "r.sqlite", REP, "--set", "measurement=corners",
                          "--set", "repeats=5", "--set", "bidirectional.runs=5")
    iso = doc["iso9283"]
    assert set(iso) == {"P1", "P2", "P3", "P4", "P5"}
    assert all(r["n"] == 5 and r["RP_l_um"] is not None for r in iso.values())
    x = doc["iso230_2"]["x-axis"]
    # the simulated X axis has 1.5 um of backlash: the reversal value finds it
    assert 0.5e-3 < x["B_mm"] < 3.5e-3, x
    assert x["R_mm"] > 0


def test_image_mode_is_the_same_with_and_without_workers(capsys, tmp_path):
    """Parallel image measurement (prefetch) records exactly what a sequential run records."""
    import pandas as pd

    proto = tmp_path / "dist.yaml"
    text = Path(DIST).read_text().replace("axes: [x, y, z]", "axes: [z]")
    proto.write_text(text.replace("steps: 10", "steps: 2").replace(
        "platform: platforms/", f"platform: {REPO / 'protocols' / 'platforms'}/"))
    tables = []
    for workers in ("0", "2"):
        db = tmp_path / f"w{workers}.sqlite"
        code, doc, err = cli(capsys, "run", str(proto), "--store", str(db),
                             "--set", f"optics.workers={workers}", "--json")
        assert code == 0, err
        csv = tmp_path / f"w{workers}.csv"
        code, _, err = cli(capsys, "export", doc["run_id"], "--store", str(db), "-o", str(csv))
        assert code == 0, err
        tables.append(pd.read_csv(csv))
    assert len(tables[0]) == 3 and (tables[1]["status"] == "ok").all()
    pd.testing.assert_frame_equal(tables[0], tables[1])


def test_resumed_run_records_what_an_uninterrupted_run_records(tmp_path):
    from seeprobe.api import load_protocol, runner
    from seeprobe.kinds.five_axis.experiment import SingleAxisDistance
    from seeprobe.store import Store, samples_table

    loaded = load_protocol(DIST, ["measurement=corners", "distance.steps=4"])
    whole = Store(tmp_path / "whole.sqlite")
    ref = runner(loaded, whole).start()
    assert ref.status == "completed"

    calls = {"n": 0}
    original = SingleAxisDistance.measure

    def flaky(self, step, seq):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return original(self, step, seq)

    store = Store(tmp_path / "resumed.sqlite")
    SingleAxisDistance.measure = flaky
    try:
        first = runner(loaded, store).start()
    finally:
        SingleAxisDistance.measure = original
    assert first.status == "interrupted" and first.samples == 6
    again = runner(loaded, store).resume(first.run_id)
    assert again.status == "completed" and again.samples == ref.samples
    a = samples_table(whole, ref.run_id, truth=True)
    b = samples_table(store, first.run_id, truth=True)
    import pandas as pd

    pd.testing.assert_frame_equal(a, b)


def test_distance_check_u_d_e_covers_the_exact_model(capsys, tmp_path):
    """With the exact model d_e is noise only: d_e/u(d_e) scatters like N(0, 1) (a u twice too
    large or small fails the spread bounds)."""
    doc = run_and_analyze(capsys, tmp_path / "u.sqlite", DIST, *FAST, "--set", "repeats=3")
    z = np.concatenate([np.array(v["d_e_um"]) / np.array(v["u_d_e_um"])
                        for v in doc["distance_check"].values()])
    assert z.size == 90
    assert 0.7 < np.std(z, ddof=1) < 1.4, np.std(z, ddof=1)
    assert np.mean(np.abs(z) <= 2.0) >= 0.88


def test_ill_conditioned_pose_set_is_warned(capsys, tmp_path):
    text = Path(CAL).read_text().replace("identification:\n",
                                         "identification:\n  a_range_deg: [-0.1, 0.1]\n")
    text = text.replace("platform: platforms/", f"platform: {REPO / 'protocols' / 'platforms'}/")
    proto = tmp_path / "ill.yaml"
    proto.write_text(text)
    doc = run_and_analyze(capsys, tmp_path / "w.sqlite", str(proto), *FAST,
                          "--set", "identification.poses=24", "--set", "validation.poses=0")
    assert doc["calibration"]["condition_number"] > 1e3
    assert any("ill-conditioned" in w for w in doc["warnings"])


def test_identification_max_iterations_of_the_protocol_is_used(capsys, tmp_path):
    doc = run_and_analyze(capsys, tmp_path / "m.sqlite", CAL, *FAST,
                          "--set", "identification.poses=24", "--set", "validation.poses=0",
                          "--set", "identification.refine_camera=false",
                          "--set", "identification.max_iterations=1")
    ident = doc["calibration"]["identification"]
    assert ident["iterations"] == 1 and not ident["converged"]
