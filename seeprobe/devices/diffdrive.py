"""A simulated differential-drive robot with ground truth (the NXT study's robot).

Error model, all seeded per step: the start placement scatters (σ mm, σ deg), the right
wheel runs faster by a fixed bias (so a straight run drifts left, as in the study), and each
run's traction scales each wheel's speed by its own Gaussian factor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seeprobe.kinematics.diffdrive import drive_end_pose

Pose = tuple[float, float, float]


def commanded_wheel_speeds(path: str, speed_mm_s: float, turn_rate_pct: float) -> tuple[float, float]:
    """(v_left, v_right) the program commands: the inner wheel slowed by the turn rate."""
    slow = speed_mm_s * (100.0 - turn_rate_pct) / 100.0
    if path == "straight":
        return (speed_mm_s, speed_mm_s)
    if path == "left":
        return (slow, speed_mm_s)
    if path == "right":
        return (speed_mm_s, slow)
    raise ValueError(f"unknown path {path!r} (straight, left or right)")


def program_end_pose(start: Pose, path: str, *, speed_mm_s: float, turn_rate_pct: float,
                     wheel_base_mm: float, duration_s: float) -> Pose:
    """The end pose the program intends (no bias, no noise): the study's 'true pose'.

    Examples
    --------
    >>> program_end_pose((0.0, 0.0, 0.0), "straight", speed_mm_s=100.0, turn_rate_pct=10.0,
    ...                  wheel_base_mm=120.0, duration_s=2.0)
    (200.0, 0.0, 0.0)
    """
    v_l, v_r = commanded_wheel_speeds(path, speed_mm_s, turn_rate_pct)
    return drive_end_pose(start, v_l, v_r, wheel_base_mm, duration_s)


@dataclass(frozen=True)
class SimulatedDiffDrive:
    speed_mm_s: float = 180.0
    duration_s: float = 3.0
    turn_rate_pct: float = 10.0
    wheel_base_mm: float = 120.0
    right_wheel_bias_pct: float = 2.0
    traction_noise_pct: float = 0.6
    start_noise_mm: float = 1.5
    start_noise_deg: float = 0.4

    def place(self, nominal_start: Pose, rng: np.random.Generator) -> Pose:
        """Where the operator actually puts the robot on the start template."""
        dx, dy = rng.normal(0.0, self.start_noise_mm, size=2)
        dt = rng.normal(0.0, self.start_noise_deg)
        return (nominal_start[0] + dx, nominal_start[1] + dy, nominal_start[2] + dt)

    def drive(self, start_true: Pose, path: str, rng: np.random.Generator) -> Pose:
        """The true end pose of one run from ``start_true``."""
        v_l, v_r = commanded_wheel_speeds(path, self.speed_mm_s, self.turn_rate_pct)
        v_r *= 1.0 + self.right_wheel_bias_pct / 100.0
        traction = 1.0 + rng.normal(0.0, self.traction_noise_pct / 100.0, size=2)
        return drive_end_pose(
            start_true, v_l * traction[0], v_r * traction[1], self.wheel_base_mm, self.duration_s
        )
