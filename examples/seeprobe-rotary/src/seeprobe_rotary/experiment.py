"""The experiment of ``rotary-axis-positioning``: a rotary axis indexed through its targets.

ISO 230-2 (rotary axes): in each of M cycles the axis visits the N targets in increasing
order, each approached in the positive direction from ``overrun_deg`` below, then in
decreasing order, each approached from above. For C the linear axes stay where the board's
centre (on the C axis) sits at the camera's focus; for A, whose line is below the table,
they follow so that the board stays in view. The camera measures ``T_cam_target``; the
analysis takes the axis angle from the rotation between poses, which the camera's
translation does not change.
"""

from __future__ import annotations

import numpy as np

from seeprobe.plugin import (
    FiveAxisExperiment,
    ProtocolError,
    Rig,
    Step,
    only_moved,
    plan_focus_poses,
    pose_step,
)

#: index of the axis in the platform's q = (x, y, z, a, c)
_INDEX = {"a": 3, "c": 4}
_DEFAULT_RANGE = {"c": (-165.0, 165.0), "a": (-25.0, 25.0)}


def default_targets(n: int, lo: float, hi: float, seed: int) -> np.ndarray:
    """``n`` targets over ``[lo, hi]``, irregularly spaced (ISO 230-2: periodic errors are
    not sampled in phase), the ends kept, rounded to 1 mdeg.

    Examples
    --------
    >>> t = default_targets(5, -100.0, 100.0, 0)
    >>> float(t[0]), float(t[-1]), bool(np.all(np.diff(t) > 0))
    (-100.0, 100.0, True)
    """
    base = np.linspace(lo, hi, n)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x2302, 0xC]))
    jitter = rng.uniform(-0.3, 0.3, n) * (base[1] - base[0])
    jitter[[0, -1]] = 0.0
    return np.round(base + jitter, 3)


def visiting_order(n_targets: int, cycles: int) -> list[tuple[int, int, int]]:
    """``(cycle, target index, direction)`` in the order of the test: each cycle up through
    the targets, then down.

    Examples
    --------
    >>> visiting_order(2, 1)
    [(1, 0, 1), (1, 1, 1), (1, 1, -1), (1, 0, -1)]
    """
    out = []
    for cycle in range(1, cycles + 1):
        out += [(cycle, i, +1) for i in range(n_targets)]
        out += [(cycle, i, -1) for i in reversed(range(n_targets))]
    return out


class RotaryAxisPositioning(FiveAxisExperiment):
    """ISO 230-2 bidirectional cycles of the C (or A) axis, measured by the camera."""

    def targets_deg(self) -> np.ndarray:
        r = self.protocol.rotary
        if r.targets_deg:
            return np.array(sorted(set(r.targets_deg)), float)
        lo, hi = r.range_deg or _DEFAULT_RANGE[r.axis]
        return default_targets(r.targets, lo, hi, self.protocol.seed)

    def plan_steps(self, rig: Rig) -> list[Step]:
        p = self.protocol
        r = p.rotary
        j = _INDEX[r.axis]
        targets = self.targets_deg()
        centre = rig.board.centre_mm
        if r.axis == "c":
            q0 = plan_focus_poses([0.0], [0.0], rig.geometry, rig.focus,
                                  point_target_mm=centre)[0]
            poses = np.repeat(q0[None, :], targets.size, axis=0)
            poses[:, j] = targets
        else:
            poses = plan_focus_poses(targets, np.zeros(targets.size), rig.geometry,
                                     rig.focus, point_target_mm=centre)
        steps = []
        for si, (cycle, i, direction) in enumerate(visiting_order(targets.size, r.cycles)):
            q = poses[i]
            pre = q.copy()
            pre[j] -= direction * r.overrun_deg
            sign = "+" if direction > 0 else "-"
            steps.append(pose_step(rig, p.frames, f"{r.axis}-axis", 0, cycle,
                                   f"t{i + 1:02d}{sign}", si, q, [only_moved(pre), only_moved(q)],
                                   direction=direction, target_deg=float(targets[i])))
        if not steps:
            raise ProtocolError(["rotary: no targets"])
        return steps
