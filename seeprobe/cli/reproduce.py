"""Commands of this room are added here by the issue that builds them."""

from seeprobe.cli.app import app  # noqa: F401
