"""What a benchmark result records about the machine it ran on (this machine is shared and noisy)."""

from __future__ import annotations

from pathlib import Path


def autogroup_nice() -> int | None:
    """The nice value of this session's scheduler autogroup, or None where the kernel has none.

    With ``sched_autogroup`` the kernel shares the CPU per session, so a process's own nice
    says little against other sessions; this is the number that does.
    """
    try:
        return int(Path("/proc/self/autogroup").read_text().split()[-1])
    except (OSError, ValueError):
        return None
