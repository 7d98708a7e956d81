"""``seeprobe store copy SRC DST [RUN_ID...]``: runs from one store to another."""

from __future__ import annotations

from typing import Annotated

import typer

from seeprobe import api
from seeprobe.cli.app import app
from seeprobe.cli.common import emit_json, stderr_console
from seeprobe.cli.options import JsonOpt

store_app = typer.Typer(help="Move runs between stores (an SQLite file, a postgresql:// URL).",
                        no_args_is_help=True)
app.add_typer(store_app, name="store")


@store_app.command("copy")
def copy_cmd(
    src: Annotated[str, typer.Argument(help="store to copy from (file or postgresql:// URL)")],
    dst: Annotated[str, typer.Argument(help="store to copy to (created when a missing file)")],
    run_ids: Annotated[list[str] | None, typer.Argument(
        help="runs to copy: ids, unique prefixes or 'latest' (default: all)")] = None,
    json_: JsonOpt = False,
) -> None:
    """Copy runs with their samples, frames, events and provenance; a run DST already holds
    with the same content is left alone, an earlier state of it (copied while it ran) gets
    what it lacks, different content is refused (exit 2) and nothing is copied."""
    result, location = api.copy_runs(src, dst, run_ids or ())
    if json_:
        emit_json(result)
        return
    stderr_console.print(
        f"copied {len(result.copied)} runs and carried on {len(result.extended)}"
        f" ({result.samples_copied} samples) to {location}; {len(result.unchanged)} already"
        " there with the same content", highlight=False,
        markup=False, soft_wrap=True)
