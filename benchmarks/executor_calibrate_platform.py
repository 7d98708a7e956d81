"""calibrate-platform through the executor: local process pool vs a 2-worker Dask LocalCluster.

Records a DATA_DIR once (rendered board images at known motor values of a simulated
platform, as a rig would record them, plus motors.csv and camera.yaml). Each backend —
``workers=1`` (in this process), the local pool of 2 processes, Dask (a LocalCluster of 2
single-thread worker processes, started before the timing, as a cluster is) — first runs the
whole ``calibrate-platform`` once (``api.calibrate_platform``, two-step identification without
the camera refinement, which is serial and the same whatever the backend): that warms its
workers up and gives its MODEL document. Then the per-image step the executor runs
(:func:`seeprobe.kinds.five_axis.offline.measure_images`) is timed in alternating rounds.
Reports the median wall time and images/s per backend, the ratio Dask / local (of the
medians, and per round: the two backends timed back to back, so a change of the machine's
load between rounds does not enter it), the load before each round, and whether the three
models (and every round's measurements) are identical. On this shared machine run it in a
session of its own with autogroup nice -15 (see benchmarks/executor_youbot_camera.py).

Usage: ``python benchmarks/executor_calibrate_platform.py [--images 40] [--rounds 5]``.
Writes ``benchmarks/results/executor_calibrate_platform.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from machine import autogroup_nice  # benchmarks/ is on sys.path when a benchmark runs as a script

from seeprobe import api
from seeprobe.devices.five_axis import PlatformWorld
from seeprobe.execute import make_executor
from seeprobe.execute.dask import LOCAL_CLUSTER_CONFIG, DaskExecutor
from seeprobe.kinematics import PlatformGeometry, plan_identification
from seeprobe.vision.boards import parse_board
from seeprobe.vision.camera_model import CameraModel, save_camera
from seeprobe.vision.synthetic import PlanarLayer, RenderEffects, checkerboard_texture, render

REPO = Path(__file__).resolve().parents[1]
PLATFORM = REPO / "protocols" / "platforms" / "paper-platform.yaml"
OUT = REPO / "benchmarks" / "results" / "executor_calibrate_platform.json"


def record(folder: Path, n: int) -> None:
    g = PlatformGeometry.paper()
    world = PlatformWorld.from_seed(g, 4, unmodelled_errors=False)
    camera = CameraModel.from_focal(2400.0, (1280, 1024))
    camera = CameraModel(camera.camera_matrix, camera.dist_coeffs, camera.image_size,
                         std={"fx": 1.2, "fy": 1.2, "cx": 1.0, "cy": 1.0, "k1": 0.01})
    save_camera(camera, folder / "camera.yaml")
    Q = plan_identification(g, n, focus_point_cam_mm=[0, 0, 200],
                            rng=np.random.default_rng(5)).Q
    board = parse_board("checkerboard:14x14:2")
    tex = checkerboard_texture(board, margin_mm=2.0)
    rows = ["image,x_mm,y_mm,z_mm,a_deg,c_deg"]
    for i, q in enumerate(Q):
        img = render(camera, [PlanarLayer(tex, world.T_cam_target(q)[0])],
                     RenderEffects(supersample=1, noise_sigma=1.0), rng=np.random.default_rng(i))
        cv2.imwrite(str(folder / f"img{i:03d}.png"), img)
        rows.append(f"img{i:03d}.png," + ",".join(f"{v:.6f}" for v in q))
    (folder / "motors.csv").write_text("\n".join(rows) + "\n")


def calibrate(folder: Path, executor) -> dict:
    return api.calibrate_platform(folder, PLATFORM, executor=executor, refine_camera=False)[1]


def measure(folder: Path, executor) -> tuple[float, list]:
    from seeprobe.kinds.five_axis.offline import _read_data_dir, measure_images
    from seeprobe.kinematics import forward

    d = _read_data_dir(folder, PLATFORM, ())
    priors = forward(d.Q, d.platform.geometry, d.platform.phi)
    t0 = time.perf_counter()
    frames = measure_images(d.paths, priors, d.camera, d.board, executor)
    return time.perf_counter() - t0, [f.get("t_x_mm") for f in frames]



def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        record(folder, args.images)
        backends = {"workers=1": make_executor(1), "local:2": make_executor(2),
                    "dask:2": DaskExecutor("local:2")}
        times: dict[str, list[float]] = {k: [] for k in backends}
        load: list[float] = []
        models: dict[str, dict] = {}
        measured: dict[str, list] = {}
        try:
            for name, ex in backends.items():  # warm-up: workers started, imports done
                models[name] = calibrate(folder, ex)
            for r in range(args.rounds):
                load.append(round(os.getloadavg()[0], 2))
                names = list(backends) if r % 2 == 0 else list(reversed(backends))
                for name in names:
                    wall, values = measure(folder, backends[name])
                    times[name].append(wall)
                    measured.setdefault(name, values)
                    assert values == measured[name]
        finally:
            for ex in backends.values():
                ex.close()
    med = {k: statistics.median(v) for k, v in times.items()}
    per_round = [a / b for a, b in zip(times["local:2"], times["dask:2"], strict=True)]
    doc = {
        "benchmark": "calibrate-platform: local pool vs 2-worker Dask LocalCluster",
        "images": args.images, "image_size_px": [1280, 1024], "rounds": args.rounds,
        "load_average_1min": load, "cpu_count": os.cpu_count(),
        "autogroup_nice": autogroup_nice(),
        "dask_local_cluster_config": LOCAL_CLUSTER_CONFIG,
        "wall_s": {k: [round(t, 2) for t in v] for k, v in times.items()},
        "median_wall_s": {k: round(v, 2) for k, v in med.items()},
        "median_images_per_s": {k: round(args.images / v, 3) for k, v in med.items()},
        "throughput_dask_over_local": round(med["local:2"] / med["dask:2"], 3),
        "throughput_dask_over_local_per_round": [round(x, 3) for x in per_round],
        "median_of_per_round_ratios": round(statistics.median(per_round), 3),
        "speedup_local2_over_workers1": round(med["workers=1"] / med["local:2"], 3),
        "models_identical": all(models[k] == models["workers=1"] for k in models),
        "measurements_identical": all(measured[k] == measured["workers=1"] for k in measured),
        "timed": "measure_images (the executor's step); models from one whole calibration",
        "target": "dask throughput >= 0.8x local pool, identical models",
    }
    doc["pass"] = bool(doc["models_identical"] and doc["measurements_identical"]
                       and doc["throughput_dask_over_local"] >= 0.8)
    OUT.write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
