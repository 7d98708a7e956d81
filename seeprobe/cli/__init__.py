"""Command line of seeprobe (thin: parses, calls the rooms, prints)."""

from seeprobe.cli.app import app, main

__all__ = ["app", "main"]
