"""The command-line pieces the CLI and ``motioncue stage`` share (the stage command runs in the zygote too).

Exit codes, the error report (``motioncue: error: ...`` and the code), the login options (their
session login: :func:`motioncue.service.security.session_auth`) and ``--set``. Only click is
imported here: ``motioncue router`` and ``--help`` start fast.
"""

from __future__ import annotations

import sys

import click

from motioncue.errors import MotioncueError

#: exit codes besides 0: 2 bad input or config; 3 no zenoh session (router unreachable, login
#: refused); 4 no acknowledgement (estop); 5 a benchmark figure regressed (bench --compare);
#: 1 a flight that ended early (a stage died); 130 / 143 SIGINT / SIGTERM (128 + the signal number)
EXIT_SESSION = 3
EXIT_NO_ACK = 4
EXIT_REGRESSED = 5

PLATFORM_HELP = ("platform profile: a name (paper, full-size), a profile folder or profile.yaml, or a geometry "
                 "YAML (the paper's profile with that geometry)")


def fail(msg: str, code: int = 2) -> None:
    """Say ``motioncue: error: MSG`` on stderr and exit with ``code``."""
    click.echo(f"motioncue: error: {msg}", err=True)
    sys.exit(code)


class ReportErrors:
    """A click command (mixed in before ``click.Command`` or ``click.Group``) whose errors end the
    process as one line on stderr: no session exit 3, a motioncue error its ``exit_code`` (default 2),
    SIGINT exit 130."""

    def invoke(self, ctx):
        """Run the command; report its error (as one line) and exit with the error's code."""
        from motioncue.service.transport import SessionError

        try:
            return super().invoke(ctx)
        except SessionError as exc:
            fail(str(exc), EXIT_SESSION)
        except MotioncueError as exc:
            fail(str(exc), getattr(exc, "exit_code", 2))
        except KeyboardInterrupt:        # a SIGINT before a command installed its own handling
            click.echo("motioncue: interrupted", err=True)
            sys.exit(130)


def login_options(f):
    """``--user`` / ``--password-file`` (or MOTIONCUE_ZENOH_USER / MOTIONCUE_ZENOH_PASSWORD): the same on
    every command that opens a zenoh session."""
    f = click.option("--password-file", type=click.Path(dir_okay=False), default=None,
                     help="file holding the zenoh password (secured router); or MOTIONCUE_ZENOH_PASSWORD")(f)
    f = click.option("--user", default=None,
                     help="zenoh user (secured router); or MOTIONCUE_ZENOH_USER")(f)
    return f


def set_option(what: str = "washout"):
    """``--set KEY=VALUE`` (repeatable): override one key of the washout configuration."""
    return click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
                        help=f"override one {what} key over the YAML (repeatable), e.g. --set surge.gain=0.6; "
                             "see 'motioncue config explain washout'")
