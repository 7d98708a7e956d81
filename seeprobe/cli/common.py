"""Shared pieces of the command line: errors with exit codes, JSON output, stderr console.

Every command raises :class:`UserError` (exit 2: bad input) or :class:`RuntimeFault`
(exit 1: device, serial line, disk) instead of printing and exiting itself, so that the
one place in :func:`seeprobe.cli.app.main` turns them into a one-line message, or into the
``{"error": ..., "exit_code": N}`` document under ``--json``.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from collections.abc import Callable, Container, Iterator
from typing import Any

from rich.console import Console
from rich.markup import escape

from seeprobe.conventions import InputError, RuntimeFault, jsonable  # noqa: F401 - re-exported

#: Progress, logs and warnings go here; stdout carries only results.
stderr_console = Console(stderr=True)


#: Bad input (exit 2); the domain raises the same class as ``InputError``.
UserError = InputError


class Interrupted(Exception):
    """Ctrl-C during a run; the run is left resumable. Exit 130."""

    exit_code = 130


def emit_json(obj: Any) -> None:
    """Print exactly one JSON document on stdout (a result: anything with ``to_dict``,
    dicts, lists, numpy)."""
    sys.stdout.write(json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


def warn(message: str) -> None:
    """A warning on stderr (never on stdout, which may carry JSON)."""
    stderr_console.print(f"[yellow]warning:[/yellow] {escape(message)}", highlight=False)


def say(message: str) -> None:
    """A progress message on stderr."""
    stderr_console.print(message, highlight=False)


def image_progress(i: int, n: int, image: Any, error: str | None) -> None:
    """``[i/n] IMAGE: ok`` (or the reason it failed) on stderr, one line per image."""
    stderr_console.print(f"[{i}/{n}] {image}: {'ok' if error is None else error}",
                         highlight=False, markup=False, soft_wrap=True)


def finish_batch(n_ok: int, n_total: int, *, strict: bool = False, what: str = "image") -> None:
    """Exit 1 when no image gave a result, or with ``strict`` when any failed (the results
    are printed before this is called; the reason goes to stderr)."""
    import typer

    failed = n_total - n_ok
    if n_total and n_ok == 0:
        message = f"no {what} gave a result (0/{n_total})"
    elif strict and failed:
        message = f"{failed}/{n_total} {what}s failed (--strict)"
    else:
        return
    stderr_console.print(f"[red]seeprobe: error:[/red] {escape(message)}", highlight=False)
    raise typer.Exit(1)


def table(title: str, *columns: str, right: Container[str] | bool = (),
          no_wrap: Container[str] = ()):
    """A rich table titled ``title`` of ``columns``, right-aligned those in ``right``
    (``True``: all), never wrapping those in ``no_wrap``."""
    from rich.table import Column, Table

    return Table(*(Column(c, justify="right" if right is True or c in right else "left",
                          no_wrap=c in no_wrap) for c in columns), title=title)


def fmt(value: Any, digits: int = 4, style: str = "g") -> str:
    """A number of a result as a table cell: a float with ``digits`` in ``style`` (``g``,
    ``f``), anything else as text, ``—`` for a missing or non-finite value.

    Examples
    --------
    >>> fmt(0.0123456), fmt(2.5, 2, "f"), fmt(7), fmt(None), fmt(float("nan"))
    ('0.01235', '2.50', '7', '—', '—')
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}{style}}" if isinstance(value, float) else str(value)


def make_progress():
    """A rich progress display on stderr: description, bar, done/total, time left."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeRemainingColumn(), console=stderr_console, transient=False)


@contextlib.contextmanager
def lazy_bar(describe: Callable[[int], str]) -> Iterator[Callable[..., None]]:
    """A progress bar on stderr, opened by the first ``update(done, total, ...)`` (when the
    total is known; ``describe(total)`` names it). stdout stays free for the results."""
    bar, task = make_progress(), None

    def update(done: int, total: int, *_: object) -> None:
        nonlocal task
        if task is None:
            task = bar.add_task(describe(total), total=total)
            bar.start()
        bar.update(task, completed=done)

    try:
        yield update
    finally:
        if task is not None:
            bar.stop()
