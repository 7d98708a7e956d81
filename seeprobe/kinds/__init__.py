"""Experiment kinds: one :class:`Kind` record per protocol kind, and the one dispatch.

Each sub-package of :mod:`seeprobe.kinds` is one family of kinds (``diffdrive``, ``arm``,
``five_axis``): its protocol schema, its experiment (a pure plan plus the measurement of one
step), its analysis and its report sections, declared once in the package's ``KINDS`` tuple.
Every kind comes in through the ``seeprobe.kinds`` entry-point group: seeprobe's own
pyproject.toml registers these packages' ``KINDS`` there, and another installed package
registers its own the same way (``examples/seeprobe-rotary``). Where seeprobe's own metadata
is missing (a source tree on ``PYTHONPATH``), :func:`builtin_kinds` finds the folders here. The
runner, ``analyze``, ``report`` and ``reproduce`` all look a kind up with :func:`get_kind`.

The experiment, analysis and report functions are named as ``"module:attribute"`` and
imported when first used, so that listing kinds or validating a protocol does not load
OpenCV or scipy.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from pydantic import BaseModel

__all__ = ["ENTRY_POINT_GROUP", "Kind", "builtin_kinds", "get_kind", "kinds", "schemas"]

#: the entry-point group of kinds (built-in ones included)
ENTRY_POINT_GROUP = "seeprobe.kinds"


@dataclass(frozen=True)
class Kind:
    """One protocol kind and everything that binds it to its code.

    Parameters
    ----------
    name : the protocol's ``kind:`` value (``"diffdrive-runs"``).
    title : the title of its reports.
    schema : the pydantic model of its protocols (``kind: Literal[name]``).
    experiment : ``"module:Class"`` of its :class:`seeprobe.run.Experiment`.
    analysis : ``"module:function"``; ``function(store, run, settings) -> dict`` gives the
        ``analyze --json`` document of one of its runs (``settings`` an
        :class:`seeprobe.kinds.analysis.AnalysisSettings`).
    report_sections : ``"module:function"``; ``function(doc, analysis, table, say)`` adds
        the kind's own sections to a report, or ``None`` for the pose sections of a
        measurement table only.
    value_columns : the measured columns of its measurement table (``x_mm``, ``theta_deg``).
    package : the distribution the kind comes from (set from its entry point).
    version : that distribution's version (set from its entry point).
    """

    name: str
    title: str
    schema: type[BaseModel]
    experiment: str
    analysis: str = "seeprobe.kinds.analysis:analyze_table_run"
    report_sections: str | None = None
    value_columns: tuple[str, ...] = ()
    package: str = "seeprobe"
    version: str = ""

    def experiment_class(self) -> type:
        """The experiment class (imported on first use)."""
        return pkgutil.resolve_name(self.experiment)

    def analysis_function(self):
        """``function(store, run, settings) -> dict`` (imported on first use)."""
        return pkgutil.resolve_name(self.analysis)

    def report_function(self):
        """``function(doc, analysis, table, say)``, or ``None``."""
        return pkgutil.resolve_name(self.report_sections) if self.report_sections else None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "title": self.title, "package": self.package,
                "version": self.version,
                "schema": f"{self.schema.__module__}.{self.schema.__qualname__}",
                "experiment": self.experiment, "analysis": self.analysis,
                "report_sections": self.report_sections,
                "value_columns": list(self.value_columns)}


def builtin_kinds() -> Iterator[Kind]:
    """The kinds of seeprobe itself: the ``KINDS`` of every sub-package of this package."""
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.ispkg:
            yield from importlib.import_module(f"{__name__}.{info.name}").KINDS


@cache
def kinds() -> Mapping[str, Kind]:
    """Every known kind by name (built once): seeprobe's own (entry points, then its
    folders), then the other packages'; a second declaration of a name from another
    package is skipped with one line on stderr (the same kind met again is no clash)."""
    from seeprobe.conventions.plugins import collect

    return collect(ENTRY_POINT_GROUP, Kind, builtin_kinds, key=lambda k: k.name,
                   same=lambda a, b: a.schema is b.schema or a.experiment == b.experiment,
                   what=lambda k: f"kind {k.name!r}")


def get_kind(name: str) -> Kind:
    """The kind called ``name``; ``LookupError`` names the known ones."""
    try:
        return kinds()[name]
    except KeyError:
        raise LookupError(f"unknown kind {name!r} (expected one of "
                          f"{', '.join(kinds())})") from None


def schemas() -> dict[str, type[BaseModel]]:
    """Protocol model of each kind, for :func:`seeprobe.protocol.load_protocol`."""
    return {name: kind.schema for name, kind in kinds().items()}
