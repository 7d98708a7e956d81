"""What the runner executes: the :class:`Experiment` of a protocol kind (``seeprobe.kinds``).

An experiment has a pure plan (:meth:`Experiment.plan`: the same steps from the same
protocol, no device built, nothing kept), builds its devices once in :meth:`Experiment.open`
and turns one step into a :class:`SampleRecord`. The runner knows nothing of robots or
cameras; it plans, opens, loops, stores and resumes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel

from seeprobe.conventions import Devices
from seeprobe.conventions.angles import circular_mean_deg
from seeprobe.protocol import Step, expand
from seeprobe.store import SampleRecord


class Experiment(ABC):
    """Base of every experiment kind.

    Parameters
    ----------
    protocol : the validated pydantic protocol model.
    base_dir : folder that relative paths in the protocol are resolved from.
    operator : answers operator prompts of manual trials (``None`` for simulated devices).
    """

    def __init__(self, protocol: BaseModel, base_dir: Path, operator: Any | None = None):
        self.protocol = protocol
        self.base_dir = Path(base_dir)
        self.operator = operator

    def plan(self) -> list[Step]:
        """The steps to run, each with its moves; raise ``ProtocolError`` here for anything
        found before motion. Pure: it reads the protocol (and its files), builds no device
        and sets no attribute."""
        return expand(self.protocol)

    def open(self, steps: Sequence[Step], prior_events: Sequence[Mapping[str, str]] = ()
             ) -> Devices:
        """Build and connect the devices for the plan ``steps`` (once a session); return
        what the run's provenance records of them.

        ``prior_events`` is the stored run's event log when resuming (``{"time", "kind",
        "message"}``), so that what the earlier sessions make unsafe can be refused."""
        return Devices()

    @abstractmethod
    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        """Command the device for ``step``, capture and measure its frames."""

    def close(self) -> None:  # noqa: B027 - optional hook, most experiments hold nothing
        """Release the devices (called however the run ends)."""

    def take_events(self) -> list[tuple[str, str]]:
        """``(kind, message)`` the devices reported since the last call, for the run's event
        log (a recovered acknowledgement, where an abort stopped, a position-losing alarm)."""
        return []

    # -- helpers for subclasses ----------------------------------------------------------
    @staticmethod
    def sample_record(step: Step, frames: Sequence[dict[str, Any]], *,
                      truth: dict[str, float] | None = None, extra: dict[str, Any] | None = None,
                      ) -> SampleRecord:
        """A sample whose values are the mean of its ok frames (circular for ``_deg``).

        All frames failed → the sample is ``failed`` with the first frame's reason.
        """
        ok = [f for f in frames if f.get("status", "ok") == "ok"]
        extra = dict(extra or {})
        if len(ok) < len(frames):
            extra["frames_failed"] = len(frames) - len(ok)
        reason = None if ok else next((f.get("reason") for f in frames if f.get("reason")),
                                      "no frame measured")
        return SampleRecord(condition=step.condition, condition_index=step.condition_index,
                            trial=step.trial, sample=step.sample, sample_index=step.sample_index,
                            status="ok" if ok else "failed", reason=reason,
                            values=frame_mean(ok) if ok else {},
                            nominal=dict(step.nominal),
                            truth=truth, extra=extra or None, frames=list(frames))


def frame_mean(frames: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Mean of each numeric value over frames; circular mean for angles (``_deg``)."""
    keys = [k for k in frames[0] if k not in ("status", "reason")]
    out: dict[str, float] = {}
    for key in keys:
        vals = np.array([f[key] for f in frames if f.get(key) is not None], dtype=float)
        if vals.size == 0:
            continue
        if key.startswith("us_"):
            # systematic, common to the frames (DESIGN.md): averaging does not reduce it
            out[key] = float(np.sqrt(np.mean(vals**2)))
        elif key.endswith("_deg") and not key.startswith("u_"):
            out[key] = circular_mean_deg(vals)
        elif key.startswith("u_"):
            # the instrument's uncertainty of a mean of n frames of independent noise
            out[key] = float(np.sqrt(np.mean(vals**2) / vals.size))
        else:
            out[key] = float(vals.mean())
    return out
