"""``store copy``: runs from one store to another, all or nothing per call.

A run the destination already holds is compared row by row (the run, its samples, frames and
events as stored): the same content is left alone; an earlier state of the same run (pushed
while it ran, resumed since) gets the rows it lacks; different content is refused before
anything is written. So a rig can push its file to the lab's server again and again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from seeprobe.conventions import jsonable
from seeprobe.store.db import RunDump, RunNotFound, RunStore, StoreError


class CopyConflict(StoreError):
    """The destination holds a run of the same id with different content (bad input)."""


@dataclass(frozen=True)
class CopyResult:
    """What a copy did: the runs it wrote, the runs it carried on from an earlier copy, the
    runs already there with the same content, and the samples written."""

    copied: tuple[str, ...]
    extended: tuple[str, ...]
    unchanged: tuple[str, ...]
    samples_copied: int

    def to_dict(self) -> dict[str, Any]:
        return jsonable(asdict(self))


def _difference(a: RunDump, b: RunDump) -> str:
    """What first differs between two dumps of a run, for the refusal message.

    Examples
    --------
    >>> _difference(RunDump({"status": "completed"}, (), (), ()),
    ...             RunDump({"status": "running"}, (), (), ()))
    'status completed here, running there'
    >>> _difference(RunDump({}, ({"x": 1},), (), ()), RunDump({}, (), (), ()))
    '1 samples here, 0 there'
    """
    for column, value in a.run.items():
        if b.run.get(column) != value:
            shown = (f"{value} here, {b.run.get(column)} there" if column in ("status", "seed")
                     else "differs")
            return f"{column} {shown}"
    for part in ("samples", "frames", "events"):
        ours, theirs = getattr(a, part), getattr(b, part)
        if len(ours) != len(theirs):
            return f"{len(ours)} {part} here, {len(theirs)} there"
        if ours != theirs:
            return f"{part} differ"
    return "content differs"


def copy_runs(src: RunStore, dst: RunStore, run_ids: Sequence[str] = ()) -> CopyResult:
    """Copy the runs ``run_ids`` names (ids, unique prefixes, ``latest``; all when empty).

    Raises :class:`RunNotFound` for a run ``src`` does not hold and :class:`CopyConflict`
    when ``dst`` holds one of them with different content; either way nothing is written.
    """
    ids = [src.resolve_run_id(r) for r in run_ids] if run_ids else [r.run_id for r in
                                                                     src.list_runs()]
    ids = list(dict.fromkeys(ids))
    todo: list[tuple[RunDump, RunDump | None]] = []
    unchanged = []
    for run_id in ids:  # every conflict is found before anything is written
        dump = src.dump_run(run_id)
        try:
            there = dst.dump_run(run_id)
        except RunNotFound:
            todo.append((dump, None))
            continue
        if there == dump:
            unchanged.append(run_id)
        elif dump.continues(there):
            todo.append((dump, there))
        else:
            raise CopyConflict(f"run {run_id}: {dst.location} holds a different run of that id"
                               f" ({_difference(dump, there)}); nothing"
                               " copied")
    samples = 0
    for dump, there in todo:
        dst.load_run(dump, held=there)
        samples += len(dump.samples) - (len(there.samples) if there else 0)
    return CopyResult(copied=tuple(d.run["run_id"] for d, t in todo if t is None),
                      extended=tuple(d.run["run_id"] for d, t in todo if t is not None),
                      unchanged=tuple(unchanged), samples_copied=samples)
