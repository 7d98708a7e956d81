"""Paths given as input or output: checked before any work, with a one-line reason."""

from __future__ import annotations

from pathlib import Path

from seeprobe.conventions.errors import InputError


def require_file(path: Path, what: str = "file") -> Path:
    """Return ``path`` if it names a readable file, else raise :class:`InputError`."""
    if not path.exists():
        raise InputError(f"{path}: no such {what}")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected a {what}")
    try:
        with path.open("rb"):
            pass
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror})") from None
    return path


def read_text(path: str | Path, what: str = "file", error: type[Exception] = InputError,
              errors: str = "strict") -> str:
    """The text of an input file, or ``error("PATH: no such WHAT")`` / ``"PATH: cannot be
    read (reason)"`` (each room raises its own error class)."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such {what}")
    try:
        return path.read_text(errors=errors)
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot be read ({exc})") from None


def check_writable(path: Path) -> Path:
    """Raise :class:`InputError` unless ``path`` can be created or overwritten.

    The check opens the file for appending (which changes nothing in an existing file) and
    removes it again if it did not exist: permission bits alone miss read-only mounts and
    pseudo file systems such as ``/proc``.
    """
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InputError(f"{path}: is a directory, expected a file to write")
    if not parent.is_dir():
        raise InputError(f"{path}: cannot be written (folder {parent} does not exist)")
    existed = path.exists()
    try:
        with path.open("ab"):
            pass
    except OSError as exc:
        raise InputError(f"{path}: cannot be written ({exc.strerror or exc})") from None
    if not existed:
        path.unlink(missing_ok=True)
    return path
