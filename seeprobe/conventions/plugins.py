"""Entry points: what installed packages add to seeprobe (``seeprobe.kinds``,
``seeprobe.devices``).

An entry point names a record or a tuple of records (``"pkg.module:KINDS"``). A plugin
whose import fails costs one line on stderr naming its package and the error, once per
process; every other entry point still loads.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata as metadata
import pkgutil
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from typing import Any

__all__ = ["DRIVER_GROUP", "Driver", "Loaded", "PluginProblem", "collect", "driver_names",
           "drivers", "get_driver", "load_group", "problems", "warn"]


@dataclass(frozen=True)
class Loaded:
    """One object an entry point gave, with the distribution it comes from."""

    obj: Any
    entry_point: str
    package: str
    version: str


@dataclass(frozen=True)
class PluginProblem:
    """An entry point that could not be loaded (or gave something unusable)."""

    group: str
    entry_point: str
    package: str
    message: str

    def line(self) -> str:
        """The one line shown on stderr."""
        return (f"seeprobe: plugin {self.package} ({self.group} {self.entry_point}) "
                f"is skipped: {self.message}")


_PROBLEMS: list[PluginProblem] = []


def problems() -> tuple[PluginProblem, ...]:
    """Every plugin problem met in this process so far."""
    return tuple(_PROBLEMS)


@cache
def warn(problem: PluginProblem) -> None:
    """Record ``problem`` and print its line on stderr (once per process)."""
    _PROBLEMS.append(problem)
    print(problem.line(), file=sys.stderr)


def _error_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _entry_points(group: str) -> list[metadata.EntryPoint]:
    """The group's entry points, one per (distribution, name) even when a package is
    installed twice on the path (an editable install plus a worktree on PYTHONPATH)."""
    seen: set[tuple[str, str]] = set()
    out = []
    for ep in metadata.entry_points(group=group):
        key = (ep.dist.name if ep.dist else "?", ep.name)
        if key not in seen:
            seen.add(key)
            out.append(ep)
    return out


def load_group(group: str, record_type: type) -> Iterator[Loaded]:
    """Every ``record_type`` the entry points of ``group`` give.

    An entry point may name one record or an iterable of them. Import errors, and objects
    that are not records, are reported with :func:`warn` and skipped: a broken plugin never
    stops the others.
    """
    for ep in _entry_points(group):
        package = ep.dist.name if ep.dist else ep.module.split(".")[0]
        version = ep.dist.version if ep.dist else ""
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001 - any failure of foreign code is its problem
            warn(PluginProblem(group, ep.name, package, _error_text(exc)))
            continue
        items = [obj] if isinstance(obj, record_type) else obj
        try:
            items = list(items)
        except TypeError:
            items = [obj]
        bad = [x for x in items if not isinstance(x, record_type)]
        if bad or not items:
            warn(PluginProblem(group, ep.name, package,
                               f"{ep.value} is not a {record_type.__name__} or a tuple of them"))
            continue
        for item in items:
            yield Loaded(item, ep.name, package, version)


def collect(group: str, record_type: type, builtin: Callable[[], Iterable[Any]],
            key: Callable[[Any], Any], same: Callable[[Any, Any], bool],
            what: Callable[[Any], str]) -> dict[Any, Any]:
    """Every record of ``group`` by ``key(record)``, stamped with its package and version:
    seeprobe's own first (its entry points, then ``builtin()`` for a source tree whose
    metadata does not declare them), so a plugin never replaces a built-in record. A second
    record under a key that is not ``same`` as the first is skipped with one line on stderr
    (``what(record)`` names it)."""
    from seeprobe import __version__

    plugins = [dataclasses.replace(e.obj, package=e.package, version=e.version)
               for e in load_group(group, record_type)]
    try:
        own = [dataclasses.replace(r, version=r.version or __version__) for r in builtin()]
    except Exception as exc:  # noqa: BLE001 - reported like any plugin, the others go on
        warn(PluginProblem(group, "<built-in>", "seeprobe", str(exc)))
        own = []
    found: dict[Any, Any] = {}
    for record in ([r for r in plugins if r.package == "seeprobe"] + own
                   + [r for r in plugins if r.package != "seeprobe"]):
        first = found.setdefault(key(record), record)
        if first is not record and not same(first, record):
            warn(PluginProblem(group, record.name, record.package,
                               f"{what(record)} is already declared by {first.package}"))
    return found


# -- device and camera drivers (``seeprobe.devices``) ---------------------------------------
#: the entry-point group of drivers (built-in ones included)
DRIVER_GROUP = "seeprobe.devices"
#: where seeprobe's own drivers are declared, when its metadata does not list them
_BUILTIN_DRIVERS = "seeprobe.devices.drivers:BUILTIN_DRIVERS"
ROLES = ("device", "camera")


@dataclass(frozen=True)
class Driver:
    """One driver a protocol's ``device.driver`` or ``camera.driver`` may name.

    Parameters
    ----------
    name : the value in the protocol (``"grbl"``).
    role : ``"device"`` (motion) or ``"camera"`` (frames).
    factory : ``"module:callable"``; a device driver's is called with the protocol's
        ``device`` section (a dict) and returns a controller
        (:class:`seeprobe.devices.base.MotionController`); a camera driver's with the
        ``camera`` section and the protocol's folder and returns a
        :class:`seeprobe.devices.cameras.FrameSource`. ``None``: the kind itself provides
        it (``simulated`` devices, ``synthetic`` and ``manual``).
    description : one line for ``seeprobe kinds``.
    package, version : the distribution it comes from (set from its entry point).
    """

    name: str
    role: str
    factory: str | None = None
    description: str = ""
    package: str = "seeprobe"
    version: str = ""

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"driver {self.name!r}: role must be one of {ROLES}, got {self.role!r}")

    def create(self, *args: Any, **kwargs: Any) -> Any:
        """The driver's object, from its factory (imported on first use)."""
        if self.factory is None:
            raise ValueError(f"{self.role}.driver {self.name}: provided by the protocol's kind, "
                             "not made by a factory")
        return pkgutil.resolve_name(self.factory)(*args, **kwargs)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "type": "driver", "role": self.role,
                "package": self.package, "version": self.version, "factory": self.factory,
                "description": self.description}


@cache
def drivers() -> dict[tuple[str, str], Driver]:
    """Every driver by ``(role, name)``: seeprobe's own, then the other packages'."""
    return collect(DRIVER_GROUP, Driver, lambda: pkgutil.resolve_name(_BUILTIN_DRIVERS),
                   key=lambda d: (d.role, d.name), same=lambda a, b: a.factory == b.factory,
                   what=lambda d: f"{d.role} driver {d.name!r}")


def driver_names(role: str) -> tuple[str, ...]:
    """The names a protocol's ``<role>.driver`` may take."""
    return tuple(name for r, name in drivers() if r == role)


def get_driver(role: str, name: str) -> Driver:
    """The driver ``name`` of ``role``; ``LookupError`` names the known ones."""
    try:
        return drivers()[(role, name)]
    except KeyError:
        raise LookupError(f"unknown {role} driver {name!r} (expected one of "
                          f"{', '.join(driver_names(role))})") from None
