"""``python -m motioncue`` and the ``motioncue`` command: the same program (supervised stages use it).

For ``fly`` and ``up`` the stages' zygote is started before the CLI is even imported
(:func:`motioncue.service.zygote.start_early`): its imports run while this process starts.
"""

import sys


def entry() -> None:
    """The ``motioncue`` command."""
    from motioncue.service.zygote import start_early

    start_early(sys.argv[1:])
    try:
        from motioncue.cli import main
    except KeyboardInterrupt:        # SIGINT while importing (a stage stopped during start-up): no traceback
        sys.exit(130)
    main()


if __name__ == "__main__":
    entry()
