"""``python -m motioncue``: the same program as the ``motioncue`` command (supervised stages use it)."""

import sys

try:
    from motioncue.cli import main
except KeyboardInterrupt:        # SIGINT while importing (a stage stopped during start-up): no traceback
    sys.exit(130)

main()
