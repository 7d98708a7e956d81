"""The rooms table of DESIGN.md stays true: which seeprobe package may import which.

Every ``import`` / ``from ... import`` of the package's source is read with ``ast`` (also the
ones inside functions, which run later but are dependencies all the same).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "seeprobe"

LEAVES = ("protocol", "vision", "kinematics", "store", "stats", "report", "execute")
#: room -> the rooms it may import (``conventions`` and itself are always allowed)
MAY_IMPORT: dict[str, set[str]] = {
    "conventions": set(),
    "protocol": set(),
    "vision": set(),
    "kinematics": set(),
    "store": set(),
    "stats": set(),
    "report": set(),
    "execute": set(),
    "devices": {"vision", "kinematics", "execute"},
    "run": {"protocol", "store"},
    "kinds": {"protocol", "vision", "kinematics", "store", "stats", "report", "devices", "run",
              "execute"},
    # the raw NXT data reader and the published values sit in reproduce; api offers them to
    # the commands that read a data folder
    "api": {"kinds", "protocol", "store", "stats", "report", "run", "reproduce", "vision",
            "kinematics", "devices", "execute"},
    "reproduce": {"api", "kinds", "stats", "kinematics", "report", "store", "vision", "devices",
                  "protocol"},
    # the command line parses, calls api and prints
    "cli": {"api"},
    # the public interface of plugins: names re-exported (by string) from the rooms
    "plugin": {"kinds", "protocol", "run", "store", "devices", "stats", "report", "kinematics"},
    # package metadata and ``python -m seeprobe``
    "__init__": set(),
    "__main__": {"cli"},
}


def _room(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _all_imports(path: Path) -> list[tuple[int, str]]:
    """Every module a file imports (absolute imports), with its line."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module))
            if node.module == "seeprobe":  # from seeprobe import api (not __version__)
                out += [(node.lineno, f"seeprobe.{a.name}") for a in node.names
                        if not a.name.startswith("__")]
    return out


def _imports(path: Path) -> list[tuple[int, str]]:
    return [(line, name) for line, name in _all_imports(path) if name.split(".")[0] == "seeprobe"]


def _imported_room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _violations() -> list[str]:
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        room = _room(path)
        allowed = MAY_IMPORT.get(room)
        if allowed is None:
            bad.append(f"{path.relative_to(PACKAGE.parent)}: room {room!r} is not in the table")
            continue
        for line, module in _imports(path):
            target = _imported_room(module)
            if target in (None, room, "conventions", "__init__"):
                continue
            if target not in allowed:
                bad.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {room} imports {module}")
    return bad


def test_every_import_follows_the_rooms_table():
    assert _violations() == []


def test_nothing_outside_the_cli_imports_it():
    users = {room for room, allowed in MAY_IMPORT.items() if "cli" in allowed}
    assert users == {"__main__"}


#: what a command-line module may import besides seeprobe: the standard library and the
#: command-line libraries; numbers, tables, images and files are api's
CLI_LIBRARIES = {"typer", "rich", "click"}


def _cli_library_violations(package: Path) -> list[str]:
    import sys

    bad = []
    for path in sorted((package / "cli").rglob("*.py")):
        for line, module in _all_imports(path):
            top = module.split(".")[0]
            if top not in {"seeprobe", "__future__"} | CLI_LIBRARIES | sys.stdlib_module_names:
                bad.append(f"{path.relative_to(package.parent)}:{line}: cli imports {module}")
    return bad


def test_the_cli_imports_only_api_and_the_command_line_libraries():
    """The CLI only parses and prints: its work (numpy, pandas, OpenCV, YAML, the rooms)
    is behind :mod:`seeprobe.api`."""
    assert _cli_library_violations(PACKAGE) == []


def test_the_cli_checker_sees_domain_work(tmp_path):
    fake = tmp_path / "seeprobe"
    (fake / "cli").mkdir(parents=True)
    (fake / "cli" / "x.py").write_text("import typer\nimport numpy as np\n")
    assert _cli_library_violations(fake) == ["seeprobe/cli/x.py:2: cli imports numpy"]


@pytest.mark.parametrize("leaf", LEAVES)
def test_leaf_rooms_import_no_other_room(leaf):
    assert MAY_IMPORT[leaf] == set()


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """A leaf importing another room is reported (the test can fail)."""
    fake = tmp_path / "seeprobe"
    (fake / "stats").mkdir(parents=True)
    (fake / "stats" / "x.py").write_text("def f():\n    from seeprobe.cli import main\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", fake)
    assert _violations() == ["seeprobe/stats/x.py:2: stats imports seeprobe.cli"]
