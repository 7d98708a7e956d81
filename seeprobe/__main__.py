"""``python -m seeprobe`` is the ``seeprobe`` command."""

from seeprobe.cli import main

main()
