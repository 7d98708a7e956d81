"""Load a protocol: YAML with line numbers → ``--set`` overrides → pydantic model.

Every problem is reported as ``FILE:LINE: field.path: message`` (or ``--set KEY: message``
for a bad override), all of them at once, so a user fixes a file in one pass.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from seeprobe.protocol.sections import CONNECTION_FIELDS, OPTIONAL_SECTIONS
from seeprobe.protocol.yamlsrc import (
    PathKey,
    ProtocolError,
    YamlSource,
    parse_yaml_text,
    read_protocol_file,
)


@dataclass(frozen=True)
class LoadedProtocol:
    """A validated protocol with what the runner stores about it."""

    model: BaseModel
    text: str  # the effective protocol as YAML (the file itself when nothing was overridden)
    hash: str  # sha256 of the canonical effective protocol, connection settings left out
    path: Path | None
    overrides: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return self.path.stem if self.path else "protocol"

    @property
    def base_dir(self) -> Path:
        """The folder that relative paths in the protocol (maps, cameras) are resolved from."""
        return self.path.resolve().parent if self.path else Path.cwd()

    @property
    def kind(self) -> str:
        return self.model.kind  # type: ignore[attr-defined]


def protocol_hash(model: BaseModel) -> str:
    """Hash of the canonical effective protocol, leaving out the device's connection fields."""
    data = model.model_dump(mode="json")
    for key in OPTIONAL_SECTIONS:  # absent sections leave the hash of older runs as it was
        if data.get(key) is None:
            data.pop(key, None)
    device = data.get("device")
    if isinstance(device, dict):
        for key in CONNECTION_FIELDS:
            device.pop(key, None)
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


#: protocol kind -> the pydantic model of its protocols (``seeprobe.kinds.schemas()``)
Schemas = Mapping[str, type[BaseModel]]


def load_protocol(path: str | Path, overrides: list[str] | tuple[str, ...] = (), *,
                  schemas: Schemas) -> LoadedProtocol:
    """Read, override and validate a protocol file against the model of its ``kind``;
    raise :class:`ProtocolError`. (``seeprobe.api.load_protocol`` passes the known kinds.)"""
    path = Path(path)
    text = read_protocol_file(path)
    return load_protocol_text(text, file=str(path), overrides=overrides, path=path,
                              schemas=schemas)


def load_protocol_text(text: str, *, schemas: Schemas, file: str = "<string>",
                       overrides: list[str] | tuple[str, ...] = (),
                       path: Path | None = None) -> LoadedProtocol:
    src = parse_yaml_text(text, file)
    if not isinstance(src.data, dict):
        what = "a list" if isinstance(src.data, list) else f"a {type(src.data).__name__}"
        raise ProtocolError([f"{file}:1: (top level): expected a mapping of fields, got {what}"])
    data = copy.deepcopy(src.data)
    overridden = apply_overrides(data, overrides)
    problems = _check_condition_names(data, src)
    model_cls, kind_problem = _model_for(data, src, schemas)
    if kind_problem:
        raise ProtocolError(problems + [kind_problem])
    try:
        model = model_cls.model_validate(data)
    except ValidationError as exc:
        problems += _format_errors(exc, data, src, overridden)
    if problems:
        raise ProtocolError(sorted(set(problems), key=_line_key))
    effective = text if not overrides else yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    return LoadedProtocol(model=model, text=effective, hash=protocol_hash(model), path=path,
                          overrides=tuple(overrides))


def _line_key(problem: str) -> tuple[int, str]:
    parts = problem.split(":")
    try:
        return (int(parts[1]), problem)
    except (IndexError, ValueError):
        return (0, problem)


def _model_for(data: dict, src: YamlSource, schemas: Schemas,
               ) -> tuple[type[BaseModel] | None, str | None]:
    kind = data.get("kind")
    if kind is None:
        return None, f"{src.file}:1: kind: missing field (one of {', '.join(schemas)})"
    if not isinstance(kind, str) or kind not in schemas:
        line = src.line_of(("kind",))
        return None, (f"{src.file}:{line}: kind: unknown kind {kind!r} (expected one of "
                      f"{', '.join(schemas)})")
    return schemas[kind], None


def _check_condition_names(data: dict, src: YamlSource) -> list[str]:
    problems = []
    seen: dict[str, int] = {}
    conditions = data.get("conditions")
    if isinstance(conditions, list):
        for i, cond in enumerate(conditions):
            if isinstance(cond, dict) and isinstance(cond.get("name"), str):
                name = cond["name"]
                if seen.setdefault(name, i) != i:
                    line = src.line_of(("conditions", i, "name"))
                    problems.append(
                        f"{src.file}:{line}: conditions[{i}].name: duplicate condition name "
                        f"{name!r} (first at conditions[{seen[name]}])"
                    )
    return problems


# -- --set --------------------------------------------------------------------------------
def apply_overrides(data: dict, overrides: list[str] | tuple[str, ...]) -> dict[PathKey, str]:
    """Apply ``KEY=VALUE`` overrides in place; list items are addressed by their ``name``.

    Returns the data path of each override (for error messages). VALUE is read as a YAML
    scalar. A malformed override raises ``ProtocolError(["--set KEY: message"])``.
    """
    applied: dict[PathKey, str] = {}
    for item in overrides:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ProtocolError([f"--set {item}: expected KEY=VALUE (e.g. repeats=5)"])
        if not all(part.strip() for part in key.split(".")):
            raise ProtocolError([f"--set {key}: empty part in the dotted key (e.g. "
                                 "conditions.left.repeats)"])
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            raise ProtocolError([f"--set {key}: value {raw!r} is not a YAML scalar"]) from None
        if isinstance(value, (dict, list)):
            raise ProtocolError([f"--set {key}: value must be a scalar, got {raw!r}"])
        applied[_set_path(data, key, value)] = key
    return applied


def _set_path(data: dict, key: str, value: Any) -> PathKey:
    parts = key.split(".")
    node: Any = data
    path: list[str | int] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            index = next(
                (j for j, el in enumerate(node) if isinstance(el, dict) and el.get("name") == part),
                None,
            )
            if index is None:
                names = [el.get("name") for el in node if isinstance(el, dict)]
                raise ProtocolError(
                    [f"--set {key}: no item named {part!r} in {'.'.join(parts[:i])} (names: {names})"]
                )
            path.append(index)
            if last:
                raise ProtocolError([f"--set {key}: cannot replace a whole list item"])
            node = node[index]
        elif isinstance(node, dict):
            path.append(part)
            if last:
                node[part] = value
            else:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]
                if not isinstance(node, (dict, list)):
                    raise ProtocolError(
                        [f"--set {key}: {'.'.join(parts[: i + 1])} is a value, not a section"]
                    )
        else:
            raise ProtocolError([f"--set {key}: {'.'.join(parts[:i])} is not a section"])
    return tuple(path)


# -- error formatting ---------------------------------------------------------------------
_MESSAGES = {"extra_forbidden": "unknown key", "missing": "missing field",
             "finite_number": "must be a finite number (not NaN or infinity)"}


def _format_errors(
    exc: ValidationError, data: dict, src: YamlSource, overridden: dict[PathKey, str]
) -> list[str]:
    out = []
    for err in exc.errors():
        path = _data_path(err["loc"], data)
        message = _MESSAGES.get(err["type"], err["msg"].removeprefix("Value error, "))
        if err["type"] not in _MESSAGES and not isinstance(err.get("input", {}), (dict, list)):
            message = f"{message} (got {err['input']!r})"
        override = next((k for p, k in overridden.items() if path[: len(p)] == p), None)
        if override is not None:
            out.append(f"--set {override}: {message}")
            continue
        field = _display_path(path, data)
        out.append(f"{src.file}:{src.line_of(path)}: {field}: {message}")
    return out


def _data_path(loc: tuple, data: Any) -> PathKey:
    """The prefix of a pydantic ``loc`` that walks the data (drops union type tags)."""
    path: list[str | int] = []
    node = data
    for part in loc:
        if (isinstance(node, dict) and part in node
                or isinstance(node, list) and isinstance(part, int) and part < len(node)):
            node = node[part]
            path.append(part)
        elif isinstance(node, dict) and isinstance(part, str) and not path[-1:] == [part]:
            path.append(part)  # a missing or unknown key: name it
            break
        else:
            break
    return tuple(path)


def _display_path(path: PathKey, data: Any) -> str:
    """``conditions.left.repeats`` where list items have names, else ``conditions[1]``."""
    out = ""
    node = data
    for part in path:
        if isinstance(part, int) and isinstance(node, list):
            item = node[part] if part < len(node) else None
            name = item.get("name") if isinstance(item, dict) else None
            out += f".{name}" if isinstance(name, str) else f"[{part}]"
            node = item
        else:
            out += f".{part}" if out else str(part)
            node = node.get(part) if isinstance(node, dict) else None
    return out or "(top level)"


def locate_problems(loaded: LoadedProtocol, problems: list[str]) -> list[str]:
    """``FILE:LINE: field.path: message`` for problems found after loading (planning, device
    settings) that name only their field, e.g. ``device.driver: ...``."""
    import re

    file = str(loaded.path) if loaded.path else "<protocol>"
    try:
        src = parse_yaml_text(read_protocol_file(loaded.path), file) if loaded.path else None
    except ProtocolError:
        src = None
    out = []
    for problem in problems:
        if problem.startswith((file, "<protocol>")):
            out.append(problem)
            continue
        head = problem.split(":", 1)[0]
        field = re.fullmatch(r"[A-Za-z_][\w-]*(\.[A-Za-z_][\w-]*)*", head)
        line = src.line_of(tuple(head.split("."))) if src is not None and field else 1
        out.append(f"{file}:{line}: {problem}")
    return out


__all__ = ["LoadedProtocol", "ProtocolError", "apply_overrides", "load_protocol",
           "locate_problems"]
