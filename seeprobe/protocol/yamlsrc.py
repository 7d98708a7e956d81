"""YAML loading that remembers where every value came from.

``load_yaml_with_lines`` returns the plain Python data together with a map from each
path (a tuple of keys and list indices) to the 1-based line of its YAML node, so that a
validation error on ``conditions[1].repeats`` can be reported as ``FILE:LINE: ...``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from seeprobe.conventions.errors import InputError

PathKey = tuple[str | int, ...]


class ProtocolError(InputError):
    """A protocol that cannot be used; ``problems`` holds one ``FILE:LINE: path: message``
    line per problem (the command line prints them one a line)."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


@dataclass
class YamlSource:
    """Parsed YAML data plus the line of every node (1-based)."""

    data: Any
    lines: dict[PathKey, int] = field(default_factory=dict)
    file: str = "<string>"

    def line_of(self, path: PathKey) -> int:
        """The line of ``path``, or of its nearest ancestor that has one."""
        for n in range(len(path), -1, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return 1


def _scalar(node: yaml.Node, path: PathKey, problems: list[str], file: str) -> Any:
    """A scalar node as the safe loader resolves it (int, float, bool, null, str, date)."""
    try:
        return yaml.constructor.SafeConstructor().construct_object(node, deep=True)
    except yaml.YAMLError as exc:  # an unknown tag such as ``!foo``, bad ``!!binary``
        reason = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        problems.append(f"{file}:{node.start_mark.line + 1}: {_dotted(path)}: {reason}")
        return None


def _construct(node: yaml.Node, path: PathKey, lines: dict, problems: list[str], file: str,
               open_nodes: frozenset[int] = frozenset()) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
        if id(node) in open_nodes:  # ``a: &x [*x]``: an alias inside its own anchor
            problems.append(f"{file}:{node.start_mark.line + 1}: {_dotted(path)}: recursive alias")
            return None
        open_nodes = open_nodes | {id(node)}
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = (
                key_node.value
                if key_node.tag == "tag:yaml.org,2002:str"
                else _scalar(key_node, path, problems, file)
            )
            if isinstance(key, (dict, list)):
                problems.append(f"{file}:{key_node.start_mark.line + 1}: a mapping key must be a scalar")
                continue
            if key in out:
                problems.append(
                    f"{file}:{key_node.start_mark.line + 1}: {_dotted(path + (key,))}: duplicate key"
                )
            child = path + (key,)
            out[key] = _construct(value_node, child, lines, problems, file, open_nodes)
            lines[child] = key_node.start_mark.line + 1
        return out
    if isinstance(node, yaml.SequenceNode):
        return [
            _construct(item, path + (i,), lines, problems, file, open_nodes)
            for i, item in enumerate(node.value)
        ]
    return _scalar(node, path, problems, file)


def _dotted(path: PathKey) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def parse_yaml_text(text: str, file: str = "<string>") -> YamlSource:
    """Parse YAML text; syntax errors and duplicate keys raise :class:`ProtocolError`."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else 1
        reason = exc.problem or exc.context or "invalid YAML"
        raise ProtocolError([f"{file}:{line}: (syntax): {reason}"]) from None
    except yaml.YAMLError as exc:
        raise ProtocolError([f"{file}:1: (syntax): {exc}"]) from None
    if node is None:
        raise ProtocolError([f"{file}:1: (top level): the file is empty"])
    lines: dict[PathKey, int] = {}
    problems: list[str] = []
    data = _construct(node, (), lines, problems, file)
    if problems:
        raise ProtocolError(problems)
    return YamlSource(data=data, lines=lines, file=file)


def read_protocol_file(path: Path) -> str:
    """The text of a protocol file; a missing, directory, binary or empty file raises."""
    name = str(path)
    if not path.exists():
        raise ProtocolError([f"{name}:1: (file): no such file"])
    if path.is_dir():
        raise ProtocolError([f"{name}:1: (file): is a directory, expected a protocol YAML file"])
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ProtocolError([f"{name}:1: (file): cannot be read ({exc.strerror})"]) from None
    if b"\x00" in raw:
        raise ProtocolError([f"{name}:1: (file): is a binary file, expected YAML text"])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError(
            [f"{name}:1: (file): is not UTF-8 text (byte {exc.start}), expected YAML"]
        ) from None
    if not text.strip():
        raise ProtocolError([f"{name}:1: (top level): the file is empty"])
    return text

