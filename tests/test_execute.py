"""The executor for per-image work (seeprobe.execute): order, per-job seeds, failures as
results, progress, Ctrl-C, and the same results in this process, on a local pool and on a
2-worker Dask LocalCluster."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

from seeprobe.execute import (
    Context,
    ExecutorError,
    InlineExecutor,
    job_seeds,
    make_executor,
)


def _noisy(ctx: dict, x: float, seed: np.random.SeedSequence) -> float:
    return ctx["k"] * x + float(np.random.default_rng(seed).normal())


def _fails_on_odd(x: int) -> int:
    if x % 2:
        raise ValueError(f"odd {x}\nsecond line")
    return x


def _slow(x: float) -> float:
    time.sleep(x)
    return x


def _context_pid(ctx: object, i: int) -> int:
    return id(ctx)


JOBS = [(float(i),) for i in range(12)]
CTX = Context(dict, ((("k", 3.0),),))


@pytest.fixture(scope="module")
def dask_executor():
    distributed = pytest.importorskip("distributed", reason="dask[distributed] not installed "
                                      "(the test extra has it)")
    from seeprobe.execute.dask import DaskExecutor

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        yield DaskExecutor(client=client)


def test_results_in_input_order_and_the_same_on_every_backend(dask_executor):
    expected = [3.0 * i + float(np.random.default_rng(s).normal())
                for i, s in enumerate(job_seeds(np.random.SeedSequence(11), len(JOBS)))]
    with make_executor(1) as inline, make_executor(2) as local:
        assert inline.backend == "inline" and local.backend == "local"
        for ex in (inline, local, dask_executor):
            got = ex.map(_noisy, JOBS, context=CTX, seed=np.random.SeedSequence(11))
            assert [r.index for r in got] == list(range(len(JOBS)))
            assert [r.value for r in got] == expected, ex.backend


def test_seeds_are_per_job_not_per_worker_or_batch():
    a, b = job_seeds(5, 3), job_seeds(5, 8)
    state = [s.generate_state(2).tolist() for s in a]
    assert state == [s.generate_state(2).tolist() for s in b[:3]]
    assert len({tuple(x) for x in state}) == 3
    root = np.random.SeedSequence(5)
    root.spawn(4)  # earlier spawns of the root do not shift the jobs' seeds
    assert [s.generate_state(2).tolist() for s in job_seeds(root, 3)] == state
    assert [s.generate_state(2).tolist() for s in np.random.SeedSequence(5).spawn(3)] == state


def test_failures_are_results_and_progress_sees_each(dask_executor):
    for ex in (InlineExecutor(), make_executor(2), dask_executor):
        seen = []
        got = ex.map(_fails_on_odd, [(i,) for i in range(6)], progress=seen.append)
        assert [r.ok for r in got] == [True, False] * 3
        assert got[1].error == "ValueError: odd 1" and got[1].value is None
        assert [r.value for r in got[::2]] == [0, 2, 4]
        assert sorted(r.index for r in seen) == list(range(6))
        if ex is not dask_executor:
            ex.close()


def test_context_is_built_once_per_worker():
    built = []
    ctx = Context(lambda: built.append(1) or object())
    ex = InlineExecutor()
    ids = {r.value for r in ex.map(_context_pid, [(i,) for i in range(5)], context=ctx)}
    assert len(ids) == 1 and len(built) == 1


def test_ctrl_c_cancels_pending_jobs_and_shuts_the_pool_down():
    ex = make_executor(2)
    started = time.monotonic()

    def interrupt(result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ex.map(_slow, [(0.05,)] + [(30.0,)] * 6, progress=interrupt)
    # the 30 s jobs were not waited for (3 x 30 s on two workers); starting the pool under
    # load takes a few seconds
    assert time.monotonic() - started < 20.0
    assert ex._pool is None  # closed; no worker left behind


def test_bad_worker_count_and_missing_dask_extra(monkeypatch):
    with pytest.raises(ExecutorError, match="--workers: must be >= 0"):
        make_executor(-1)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ExecutorError) as err:
        make_executor(scheduler="tcp://127.0.0.1:8786")
    assert str(err.value) == "--scheduler: Dask is not installed (pip install 'seeprobe[dask]')"
    monkeypatch.delitem(sys.modules, "distributed")
    monkeypatch.setenv("SEEPROBE_SCHEDULER", "tcp://127.0.0.1:8786")
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ExecutorError, match="seeprobe\\[dask\\]"):
        make_executor(2)  # the environment variable selects Dask


def test_cli_missing_dask_extra_is_one_line_exit_2(capsys, monkeypatch, tmp_path):
    from seeprobe.cli.app import main

    monkeypatch.setitem(sys.modules, "distributed", None)
    (tmp_path / "motors.csv").write_text("image,x_mm,y_mm,z_mm,a_deg,c_deg\n")
    code = main(["calibrate-platform", str(tmp_path), "--platform", str(tmp_path / "p.yaml"),
                 "--scheduler", "tcp://127.0.0.1:8786"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.splitlines() == [err.splitlines()[0]] and "seeprobe[dask]" in err
    # reproduce runs protocols too (rendered frames in camera mode): same options, same error
    code = main(["reproduce", "see-youbot", "--scheduler", "tcp://127.0.0.1:8786"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "seeprobe[dask]" in err[-1] and "Traceback" not in "".join(err)


# -- the commands' per-image work: the same on every backend ------------------------------
def test_platform_images_measured_alike_on_every_backend(tmp_path, dask_executor):
    """calibrate-platform's image measurement: workers=1, a local pool and Dask agree."""
    import cv2

    from seeprobe.devices.five_axis import PlatformWorld
    from seeprobe.kinds.five_axis.offline import measure_images
    from seeprobe.kinematics import PlatformGeometry, forward, plan_identification
    from seeprobe.vision.boards import parse_board
    from seeprobe.vision.camera_model import CameraModel
    from seeprobe.vision.synthetic import (
        PlanarLayer,
        RenderEffects,
        checkerboard_texture,
        render,
    )

    g = PlatformGeometry.paper()
    world = PlatformWorld.from_seed(g, 4, unmodelled_errors=False)
    camera = CameraModel.from_focal(1200.0, (640, 512))
    board = parse_board("checkerboard:14x14:2")
    tex = checkerboard_texture(board, margin_mm=2.0)
    Q = plan_identification(g, 8, focus_point_cam_mm=[0, 0, 200],
                            rng=np.random.default_rng(5)).Q[:4]
    paths = []
    for i, q in enumerate(Q):
        paths.append(tmp_path / f"img{i}.png")
        cv2.imwrite(str(paths[-1]), render(camera, [PlanarLayer(tex, world.T_cam_target(q)[0])],
                                           RenderEffects(supersample=1, noise_sigma=1.0),
                                           rng=np.random.default_rng(i)))
    paths.append(tmp_path / "missing.png")  # a failure stays that image's result
    from seeprobe.kinematics.platform_file import load_platform

    platform = load_platform(Path(__file__).resolve().parents[1] / "protocols" / "platforms"
                             / "paper-platform.yaml")
    priors = forward(np.vstack([Q, Q[:1]]), platform.geometry, platform.phi)
    counts = []
    out = {}
    with make_executor(2) as local:
        for name, ex in (("inline", None), ("local", local), ("dask", dask_executor)):
            out[name] = measure_images(paths, priors, camera, board, ex,
                                       on_image=lambda done, total: counts.append((done, total)))
    assert out["inline"][-1]["status"] == "failed" and "cannot be read" in out["inline"][-1][
        "reason"]
    assert all(f["status"] == "ok" for f in out["inline"][:-1])
    for name in ("local", "dask"):
        assert [f.get("t_x_mm") for f in out[name]] == [f.get("t_x_mm") for f in out["inline"]]
        assert [f.get("status") for f in out[name]] == [f.get("status") for f in out["inline"]]
    assert counts[-1] == (5, 5) and len(counts) == 15


def test_youbot_camera_run_is_the_same_for_any_worker_count(tmp_path, capsys):
    """Rendered frames seeded per frame: --workers 1 and 2 store the same samples."""
    from seeprobe.cli.app import main

    protocol = Path(__file__).resolve().parents[1] / "protocols" / "youbot-pick-place.yaml"
    exports = []
    for workers in ("1", "2"):
        store = tmp_path / f"w{workers}.sqlite"
        assert main(["run", str(protocol), "--store", str(store), "--set", "measurement=camera",
                     "--set", "repeats=1", "--set", "frames=2", "--workers", workers,
                     "--json"]) == 0
        capsys.readouterr()
        assert main(["export", "latest", "--store", str(store), "--frames"]) == 0
        exports.append(capsys.readouterr().out)
    assert exports[0] == exports[1]
    assert exports[0].count("\n") == 1 + 9 * 2  # header, nine placements of two frames


class _LookAheadSpy(InlineExecutor):
    """Runs every job here when submitted, but looks like a 2-worker pool, so a planar
    camera run looks ahead across samples; counts the jobs."""

    backend, workers = "spy", 2

    def __init__(self) -> None:
        self.jobs, self.warmed = 0, []

    def submit(self, fn, *args, **kw):
        self.jobs += 1
        return super().submit(fn, *args, **kw)

    def warm(self, context=None) -> None:
        self.warmed.append(context)


@pytest.mark.parametrize("protocol, sets, frames", [
    ("youbot-pick-place.yaml", ["repeats=1", "frames=1"], 9),  # nine placements, 1 frame
    ("nxt-arcs.yaml", ["repeats=1"], 6),  # three paths x (start, end), 1 frame each
])
def test_camera_runs_look_ahead_across_samples_with_the_same_result(tmp_path, capsys,
                                                                    protocol, sets, frames):
    """The look-ahead renders each frame once (its frames are the ones the step uses) and
    stores what rendering the frames step by step stores."""
    from seeprobe.cli.app import main
    from seeprobe.execute import use_executor

    path = Path(__file__).resolve().parents[1] / "protocols" / protocol
    args = ["--set", "measurement=camera", *[a for s in sets for a in ("--set", s)], "--json"]
    exports = []
    spy = _LookAheadSpy()
    for name, executor in (("inline", InlineExecutor()), ("spy", spy)):
        store = tmp_path / f"{name}.sqlite"
        with use_executor(executor):
            assert main(["run", str(path), "--store", str(store), *args]) == 0
        capsys.readouterr()
        assert main(["export", "latest", "--store", str(store), "--frames"]) == 0
        exports.append(capsys.readouterr().out)
    assert exports[0] == exports[1]
    assert exports[0].count("\n") == 1 + frames
    assert spy.jobs == frames and len(spy.warmed) == 1
