"""The typer application and the single place that maps errors to exit codes.

Commands are loaded lazily: ``seeprobe --help`` lists every command from the sources of the
command modules (read, not imported), and ``seeprobe CMD ...`` imports only ``CMD``'s module,
so the help does not wait for scipy, pandas, OpenCV or the kinematics.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import json
import os
import re
import sys
import typing
from functools import cache

import typer
import typer.core
from rich.markup import escape

try:  # typer >= 0.2x vendors click as typer._click
    from typer import _click as click
except ImportError:  # pragma: no cover - older typer depends on click
    import click  # type: ignore[no-redef]

from seeprobe import __version__
from seeprobe.cli.common import Interrupted, RuntimeFault, UserError, emit_json, stderr_console

app = typer.Typer(name="seeprobe",
                  help="Declared measurement experiments on robots and motion platforms.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)

# One module per group of commands; each adds its commands to ``app`` on import.
COMMAND_MODULES = (
    "seeprobe.cli.experiments",  # validate, run, runs, export
    "seeprobe.cli.camera",  # calibrate-camera, track
    "seeprobe.cli.pose",  # pose
    "seeprobe.cli.analyze",  # analyze
    "seeprobe.cli.platform",  # calibrate-platform, predict-pose
    "seeprobe.cli.report",  # report
    "seeprobe.cli.reproduce",  # reproduce
    "seeprobe.cli.devices",  # devices
    "seeprobe.cli.store",  # store copy
    "seeprobe.cli.kinds",  # kinds
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"seeprobe {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="print the version and exit"),
) -> None:
    """Declared measurement experiments on robots and motion platforms."""


def _load_commands() -> None:
    """Import every command module (the tests and ``seeprobe --help`` of a plugin use this)."""
    for name in COMMAND_MODULES:
        importlib.import_module(name)


def _decorated_command(node: ast.AST) -> str | None:
    """The command name of a function decorated ``@app.command("name")``, else None."""
    if not isinstance(node, ast.FunctionDef):
        return None
    for deco in node.decorator_list:
        if (isinstance(deco, ast.Call) and isinstance(deco.func, ast.Attribute)
                and deco.func.attr == "command" and getattr(deco.func.value, "id", "") == "app"):
            return str(deco.args[0].value)
    return None


def _typer_helps(tree: ast.AST) -> dict[str, str]:
    """``{variable: help}`` of the module's ``X = typer.Typer(help="...")`` sub-apps."""
    out = {}
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)
                and isinstance(node.value, ast.Call)):
            continue
        for kw in node.value.keywords:
            if kw.arg == "help" and isinstance(kw.value, ast.Constant):
                out[node.targets[0].id] = str(kw.value.value)
    return out


def _read_index(origins: dict[str, str]) -> dict[str, tuple[str, str]]:
    """``{command: (module, help)}`` read from the command modules' sources, in order: each
    registers with ``@app.command("name")`` or ``app.add_typer(sub, name="...")`` (a test
    keeps the listing read here equal to the listing of the imported modules)."""
    index: dict[str, tuple[str, str]] = {}
    for module, origin in origins.items():
        with open(origin, encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        helps = _typer_helps(tree)
        for node in ast.walk(tree):
            name = _decorated_command(node)
            if name is not None:
                index[name] = (module, ast.get_docstring(node) or "")
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                  and node.func.attr == "add_typer"):
                name = next(kw.value.value for kw in node.keywords if kw.arg == "name")
                index[name] = (module, helps[node.args[0].id])
    return index


@cache
def command_index() -> dict[str, tuple[str, str]]:
    """``{command: (module, help)}`` of :func:`_read_index`, cached in the package's
    ``__pycache__`` under the modules' sizes and modification times (parsing the sources is
    most of what ``seeprobe --help`` costs); a cache that cannot be written is skipped."""
    origins = {module: importlib.util.find_spec(module).origin for module in COMMAND_MODULES}
    stats = {module: os.stat(origin) for module, origin in origins.items()}
    key = [[module, origin, stats[module].st_mtime_ns, stats[module].st_size]
           for module, origin in origins.items()]
    cache_file = os.path.join(os.path.dirname(__file__), "__pycache__", "command_index.json")
    try:
        with open(cache_file, encoding="utf-8") as fh:
            cached = json.load(fh)
        if cached.get("key") == key:
            return {name: (m, h) for name, (m, h) in cached["index"].items()}
    except (OSError, ValueError, TypeError, KeyError):
        pass
    index = _read_index(origins)
    try:
        os.makedirs(os.path.dirname(cache_file), exist_ok=True)
        tmp = f"{cache_file}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump({"key": key, "index": index}, fh)
        os.replace(tmp, cache_file)
    except OSError:
        pass
    return index


def _modules_for(args: list[str]) -> list[str]:
    """The command modules ``args`` needs: none for the listing (it is read from the
    sources), the named command's, or all of them (an unknown name: for "did you mean")."""
    index = command_index()
    name = next((a for a in args if not a.startswith("-")), None)
    if name is None:
        return []
    return [index[name][0]] if name in index else list(COMMAND_MODULES)


# -- help that reads like a command line ---------------------------------------------------
def _clean_help(text: str | None) -> str | None:
    """Help without reStructuredText markup (``x`` -> x, :func:`f` -> f), its summary one
    paragraph (a line break in a docstring is not a break in the help)."""
    if not text:
        return text
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", text).replace("``", "")
    summary, sep, rest = inspect.cleandoc(text).partition("\n\n")
    return " ".join(summary.split()) + sep + rest


def _argument_metavar(param: typer.core.TyperArgument) -> str:
    """RUN_ID, PROTOCOL (of ``protocols``), IMAGE (of ``images``): the name a usage line shows."""
    name = (param.name or "arg").upper()
    if param.nargs != 1 and name.endswith("S") and not name.endswith("SS"):
        name = name[:-1]
    return name


def _option_metavar(param: typer.core.TyperOption) -> str:
    """An option's value as a usage line names it: N, X, PATH or TEXT (no command takes a
    choice: a value with a fixed set of forms is checked where it is parsed)."""
    if param.is_flag or param.count:
        return ""
    desc = getattr(param, "type_descriptor", None)
    if desc is None:
        return "TEXT"
    if getattr(desc, "is_path", False):
        return "PATH"
    annotation = getattr(desc, "annotation", str)
    inner = typing.get_args(annotation)
    if typing.get_origin(annotation) is list and inner:
        annotation = inner[0]
    return {int: "N", float: "X", bool: "BOOL"}.get(annotation, "TEXT")


def _readable(command: click.Command) -> None:
    """Metavars like ``PROTOCOL...`` and ``--seed N`` instead of ``{protocols}...`` and
    ``<int>``; help text without RST backticks. Applied to the built click commands, so
    every command (today's and a plugin's) reads the same."""
    command.help = _clean_help(command.help)
    command.short_help = _clean_help(command.short_help)
    for param in command.params:
        if isinstance(param, typer.core.TyperArgument):
            if param.metavar is None:
                param.metavar = _argument_metavar(param) + ("..." if param.nargs != 1 else "")
            usage = param.metavar if param.required else f"[{param.metavar}]"
            param.display_type_rich = lambda ctx: None  # the metavar names it
            param._usage_display_name = lambda usage=usage: usage
        elif isinstance(param, typer.core.TyperOption):
            if param.metavar is None:
                param.metavar = _option_metavar(param)
            param.help = _clean_help(param.help)
    help_option = command.get_help_option

    def get_help_option(ctx, help_option=help_option):
        option = help_option(ctx)
        if option is not None:
            option.metavar = ""  # a flag: no <bool>
        return option

    command.get_help_option = get_help_option
    for sub in getattr(command, "commands", {}).values():
        _readable(sub)


def build_command(args: list[str]) -> click.Command:
    """The click command for ``args``: the needed modules imported, the others listed."""
    for module in _modules_for(args):
        importlib.import_module(module)
    command = typer.main.get_command(app)
    loaded = dict(command.commands)  # type: ignore[attr-defined]
    ordered: dict[str, click.Command] = {}
    for name, (_, doc) in command_index().items():
        ordered[name] = loaded.pop(name, None) or typer.core.TyperCommand(name=name, help=doc)
    ordered.update(loaded)  # a command the index did not read (the test finds it)
    command.commands = ordered  # type: ignore[attr-defined]
    _readable(command)
    return command


def _fail(message: str, code: int, as_json: bool) -> int:
    # one line, whatever the exception's text (a YAML error, for one, spans several)
    message = "; ".join(line.strip() for line in str(message).splitlines() if line.strip())
    if as_json:
        emit_json({"error": message, "exit_code": code})
    # the message is text, not markup: "[k1, k2, ...]" or "[0]" must survive
    stderr_console.print(f"[red]seeprobe: error:[/red] {escape(message)}", highlight=False,
                         soft_wrap=True)
    return code


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``seeprobe`` console script; returns the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:  # bare ``seeprobe``: the help, and success
        args = ["--help"]
    as_json = "--json" in args
    try:
        command = build_command(args)
        result = command.main(args=args, prog_name="seeprobe", standalone_mode=False)
    except click.exceptions.UsageError as exc:  # bad flags, missing arguments
        hint = f" (see 'seeprobe {exc.ctx.info_name if exc.ctx else ''} --help')"
        code = _fail(exc.format_message() + hint.replace("seeprobe seeprobe", "seeprobe"), 2, as_json)
    except typer.Exit as exc:
        code = exc.exit_code
    except (UserError, RuntimeFault, Interrupted) as exc:
        problems = getattr(exc, "problems", None)  # a protocol's: one a line, the last the error
        for line in (problems or [])[:-1]:
            stderr_console.print(line, highlight=False, soft_wrap=True, markup=False)
        code = _fail(f"{problems[-1]}  ({len(problems)} problems)" if problems and len(problems) > 1
                     else problems[-1] if problems else str(exc), exc.exit_code, as_json)
    except (typer.Abort, KeyboardInterrupt):
        code = _fail("interrupted", 130, as_json)
    except BrokenPipeError:
        code = 0
    except Exception as exc:  # a bug: one line by default, the traceback on request
        if os.environ.get("SEEPROBE_DEBUG"):
            raise
        code = _fail(
            f"internal error: {type(exc).__name__}: {exc} (set SEEPROBE_DEBUG=1 for the traceback;"
            " please report it)",
            1,
            as_json,
        )
    else:
        code = result if isinstance(result, int) else 0
    if argv is None:  # the console script: the exit code is the process's
        sys.exit(code)
    return code
