"""``python -m motioncue``: the same program as the ``motioncue`` command (supervised stages use it)."""

from motioncue.cli import main

main()
