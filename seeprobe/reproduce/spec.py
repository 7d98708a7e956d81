"""Reading ``analysis/STUDY.yaml``: the published values, their source, tolerance and computation.

The YAML is the only place a published number is written down; the study modules look every
published value up here by its id and never repeat it in code. Layout::

    study: see-nxt
    title: ...
    seed: 001_191359af99f4f73f.txt
    data: {env: SEEPROBE_NXT_DATA, files: [...], published_at: ...}
    computations: {correct: "...", seed: "..."}     # what each row suffix means (for readers)
    published:
      table2.forward.mean_x:
        source: Table 2
        quantity: "Mean_X(mm), forward"
        value: 765.83                 # as printed (a number or, for p-values, "9.98E-01")
        tolerance: {abs: 0.01}
        computation: "mean of the forward runs' back-marker x"
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from seeprobe.conventions import load_yaml_text
from seeprobe.conventions.errors import InputError
from seeprobe.conventions.studies import analysis_dir
from seeprobe.reproduce.result import Tolerance

#: ``analysis/``: beside the ``seeprobe`` package in a checkout, else where it is installed
#: (the lookup of :func:`seeprobe.conventions.studies.analysis_dir`)
ANALYSIS_DIR = analysis_dir()


class SpecError(InputError, ValueError):
    """An analysis YAML that cannot be read; the message names the file and the field."""


@dataclass(frozen=True)
class Published:
    """One published value.

    ``printed`` keeps the text as it appears in the seed (its precision matters: "0.00E+00"
    means p < 0.005); ``value`` is its number (or the string itself for decisions).
    """

    id: str
    source: str
    quantity: str
    value: float | str
    printed: str
    tolerance: Tolerance
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StudySpec:
    """A parsed ``analysis/STUDY.yaml``."""

    study: str
    title: str
    path: Path
    published: dict[str, Published]
    raw: dict[str, Any]

    def __getitem__(self, id: str) -> Published:
        try:
            return self.published[id]
        except KeyError:
            raise SpecError(f"{self.path}: published.{id}: not declared") from None

    def value(self, id: str) -> float | str:
        """The published value of ``id``."""
        return self[id].value

    def ids(self, prefix: str = "") -> list[str]:
        """Declared ids starting with ``prefix``, in file order."""
        return [k for k in self.published if k.startswith(prefix)]


def _number(text: Any) -> float | str:
    if isinstance(text, bool):
        return str(text)
    if isinstance(text, (int, float)):
        return float(text)
    try:
        return float(str(text))
    except ValueError:
        return str(text)


def load_spec(study: str) -> StudySpec:
    """Load and check ``analysis/<study>.yaml`` (:data:`ANALYSIS_DIR`).

    Raises
    ------
    SpecError
        When the file is missing, is not YAML, or a published entry lacks a field.
    """
    path = ANALYSIS_DIR / f"{study}.yaml"
    if not path.is_file():
        raise SpecError(f"{path}: no analysis declared for study {study!r}")
    raw = load_yaml_text(path.read_text(encoding="utf-8"), str(path), SpecError)
    if not isinstance(raw, dict) or not isinstance(raw.get("published"), dict):
        raise SpecError(f"{path}: expected a mapping with a 'published' mapping")
    published: dict[str, Published] = {}
    for id, entry in raw["published"].items():
        where = f"{path}: published.{id}"
        if not isinstance(entry, dict):
            raise SpecError(f"{where}: expected a mapping")
        for key in ("source", "quantity", "value"):
            if key not in entry:
                raise SpecError(f"{where}: missing '{key}'")
        try:
            tol = Tolerance.from_dict(entry.get("tolerance"))
        except (TypeError, ValueError) as exc:
            raise SpecError(f"{where}.tolerance: {exc}") from None
        printed = entry.get("printed", entry["value"])
        extra = {k: v for k, v in entry.items()
                 if k not in ("source", "quantity", "value", "printed", "tolerance")}
        published[str(id)] = Published(
            id=str(id), source=str(entry["source"]), quantity=str(entry["quantity"]),
            value=_number(entry["value"]), printed=str(printed), tolerance=tol, extra=extra)
    return StudySpec(study=str(raw.get("study", study)), title=str(raw.get("title", study)),
                     path=path, published=published, raw=raw)


@contextmanager
def simulated_run(protocol: Path, overrides: Sequence[str], name: str
                  ) -> Iterator[tuple[Any, Any, str]]:
    """Run ``protocol`` in-process into a temporary store ``name.sqlite`` that lives for
    the ``with``; yields ``(loaded protocol, store, run id)``.

    Raises
    ------
    seeprobe.protocol.ProtocolError
        A protocol or override that does not validate.
    RuntimeError
        A run that did not complete.
    """
    from seeprobe import api
    from seeprobe.store import Store

    loaded = api.load_protocol(protocol, list(overrides))
    with tempfile.TemporaryDirectory(prefix="seeprobe-reproduce-") as tmp, \
            Store(Path(tmp) / f"{name}.sqlite") as store:
        outcome = api.runner(loaded, store).start()
        if outcome.status != "completed":
            raise RuntimeError(f"simulated run {outcome.run_id} ended {outcome.status}")
        yield loaded, store, outcome.run_id
