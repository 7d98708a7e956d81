"""Plans are pure: the same steps from the same protocol, no device built, nothing kept on the
experiment; the steps carry their moves, and the five-axis experiment executes those moves."""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from seeprobe import api
from seeprobe.protocol import step_seed

REPO = Path(__file__).resolve().parents[1]
PROTOCOLS = sorted((REPO / "protocols").glob("*.yaml"))


@pytest.fixture
def no_devices(monkeypatch):
    """Any device built while planning fails the test."""
    import seeprobe.devices.arm as arm
    import seeprobe.devices.diffdrive as diffdrive
    import seeprobe.devices.five_axis as five_axis
    import seeprobe.kinds.arm.experiment as arm_exp
    import seeprobe.kinds.diffdrive.experiment as dd_exp
    import seeprobe.kinds.five_axis.experiment as fa_exp
    import seeprobe.kinds.planar as planar

    def refuse(*args, **kwargs):
        raise AssertionError("a device was built while planning")

    for module, name in ((five_axis, "SimulatedFiveAxis"), (fa_exp, "SimulatedFiveAxis"),
                         (fa_exp, "PlatformWorld"), (diffdrive, "SimulatedDiffDrive"),
                         (dd_exp, "SimulatedDiffDrive"), (arm, "SimulatedArm"),
                         (arm_exp, "SimulatedArm"), (planar, "make_sensor")):
        monkeypatch.setattr(module, name, refuse)
    monkeypatch.setattr("seeprobe.conventions.plugins.get_driver", refuse)


@pytest.mark.parametrize("path", PROTOCOLS, ids=lambda p: p.stem)
def test_a_plan_is_pure(path, no_devices):
    loaded = api.load_protocol(path)
    experiment = api.get_kind(loaded.kind).experiment_class()(loaded.model, loaded.base_dir)
    before = copy.copy(vars(experiment))
    steps = experiment.plan()
    assert vars(experiment) == before  # the plan kept nothing on the experiment
    assert experiment.plan() == steps  # and gives the same steps again
    fresh = api.get_kind(loaded.kind).experiment_class()(loaded.model, loaded.base_dir)
    assert fresh.plan() == steps
    assert len({s.key for s in steps}) == len(steps)


def test_a_grbl_plan_needs_no_port(no_devices):
    loaded = api.load_protocol(REPO / "protocols" / "single-axis-distance.yaml",
                               ["device.driver=grbl", "device.port=/dev/nonexistent"])
    steps = api.plan(loaded)
    assert steps and all(set(m) == {"x", "y", "z"} for s in steps for m in s.moves)


def test_five_axis_steps_carry_their_moves_and_place_in_the_run():
    from seeprobe.kinds.five_axis.experiment import only_moved

    loaded = api.load_protocol(REPO / "protocols" / "five-axis-repeats.yaml")
    steps = api.plan(loaded)
    d = loaded.model.device
    for step in steps:
        q = np.asarray(step.params["q"])
        assert step.moves[-1] == only_moved(q)  # the last move reaches the measured pose
        if "target_mm" not in step.params:  # the pose is approached from below on every axis
            pre = np.array([step.moves[0][k] for k in "xyzac"])
            assert np.allclose(q - pre, [d.approach_mm] * 3 + [d.approach_deg] * 2)
    progress = [s.params["progress"] for s in steps]
    assert progress[0] == 0.0 and progress[-1] == 1.0 and np.all(np.diff(progress) > 0)


def test_the_experiment_executes_the_steps_moves():
    """Changing a step's moves changes where the controller goes: no hidden command table."""
    loaded = api.load_protocol(REPO / "protocols" / "single-axis-distance.yaml",
                               ["measurement=ideal", "device.unmodelled_errors=false"])
    experiment = api.get_kind(loaded.kind).experiment_class()(loaded.model, loaded.base_dir)
    steps = experiment.plan()
    experiment.open(steps)
    try:
        step = steps[3]
        seq = step_seed(loaded.model.seed, step)
        moved = replace(step, moves=tuple({**m, "y": m["y"] + 2.0} for m in step.moves))
        a = experiment.measure(step, seq).values
        b = experiment.measure(moved, seq).values
    finally:
        experiment.close()
    assert b["y_mm"] - a["y_mm"] == pytest.approx(2.0, abs=0.01)
    assert b["x_mm"] == pytest.approx(a["x_mm"], abs=0.01)
