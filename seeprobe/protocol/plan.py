"""A plan is data: the ordered steps (condition × trial × sample) a run executes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel


@dataclass(frozen=True)
class Step:
    """One sample to measure: its key, how many frames, the nominal values, the motion
    commands that reach it and kind parameters.

    ``moves`` are absolute axis targets sent in order (``({"x": 9.0}, {"x": 10.0})``: an
    approach from below): the plan only says them, the experiment's devices execute them.
    """

    condition: str
    condition_index: int
    trial: int  # numbered from 1
    sample: str
    sample_index: int
    frames: int = 1
    nominal: dict[str, float] = field(default_factory=dict)
    moves: tuple[dict[str, float], ...] = ()
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, int, str]:
        return (self.condition, self.trial, self.sample)

    @property
    def label(self) -> str:
        return f"{self.condition} #{self.trial} {self.sample}"


def step_seed(seed: int, step: Step) -> np.random.SeedSequence:
    """The step's own entropy (DESIGN.md), so a resumed run records exactly what an
    uninterrupted one would."""
    return np.random.SeedSequence([seed, step.condition_index, step.trial, step.sample_index])


def expand(model: BaseModel) -> list[Step]:
    """Condition → trial → sample steps of a protocol with ``conditions`` and ``samples``."""
    samples = list(getattr(model, "samples", None) or ["measure"])
    return [Step(condition=cond.name, condition_index=ci, trial=trial, sample=sample,
                 sample_index=si, frames=model.frames,  # type: ignore[attr-defined]
                 nominal=dict(cond.nominal))
            for ci, cond in enumerate(model.conditions)  # type: ignore[attr-defined]
            for trial in range(1, model.repeats_of(cond) + 1)  # type: ignore[attr-defined]
            for si, sample in enumerate(samples)]
