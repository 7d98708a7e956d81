"""The runner: executes a plan against devices, one stored transaction per sample."""

from seeprobe.run.experiment import Experiment
from seeprobe.run.runner import ResumeMismatch, Runner, RunOutcome

__all__ = ["Experiment", "ResumeMismatch", "RunOutcome", "Runner"]
