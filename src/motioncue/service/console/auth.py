"""Operator logins of the console: a ``user:password`` file and session tokens (transport-free).

The file has the format of zenoh's credentials (``motioncue.service.security.read_credentials``).
Without one, :meth:`Operators.generated` makes a single operator with a random password that
the console prints once on stderr. A login gives a random token (the page keeps it in an
HttpOnly cookie); every action (e-stop, release, washout change) needs a valid token. A wrong
login is refused and logged with the peer's address, after a short delay.
"""

from __future__ import annotations

import hmac
import secrets
import sys
import time
from pathlib import Path

#: how long a login stays valid (s)
SESSION_TTL_S = 12 * 3600.0
#: the operator of a console started without --operators
DEFAULT_OPERATOR = "operator"


def log(msg: str) -> None:
    """One line of the console's log on stderr: ``motioncue[console] msg``."""
    print(f"motioncue[console] {msg}", file=sys.stderr, flush=True)


class Operators:
    """Who may act, and their current logins.

    Parameters
    ----------
    users : dict
        User -> password.
    ttl_s : float
        A token's lifetime (s).
    clock : callable
        Monotonic seconds (injected: tests).
    """

    def __init__(self, users: dict[str, str], ttl_s: float = SESSION_TTL_S, clock=time.monotonic):
        if not users:
            raise ValueError("at least one operator is needed")
        self.users = dict(users)
        self.ttl_s = ttl_s
        self.clock = clock
        self.tokens: dict[str, tuple[str, float]] = {}
        self.refused = 0

    @classmethod
    def from_file(cls, path: str | Path) -> "Operators":
        """The operators of a ``user:password`` file (ConfigError naming the file and line when malformed)."""
        from motioncue.service.security import read_credentials

        return cls(read_credentials(path))

    @classmethod
    def generated(cls) -> tuple["Operators", str]:
        """One operator, :data:`DEFAULT_OPERATOR`, with a random password; returns (operators, password)."""
        pw = secrets.token_urlsafe(12)
        return cls({DEFAULT_OPERATOR: pw}), pw

    def login(self, user: str, password: str, peer: str = "?") -> str | None:
        """A token for a right user and password; None (refused, logged) otherwise."""
        want = self.users.get(user)
        # compare in constant time, also for an unknown user
        ok = hmac.compare_digest((want or "\0" * 16).encode(), str(password).encode()) and want is not None
        if not ok:
            self.refused += 1
            log(f"refused the operator login of user {user!r} from {peer} (wrong user or password)")
            return None
        token = secrets.token_urlsafe(24)
        self.tokens[token] = (user, self.clock() + self.ttl_s)
        log(f"operator {user!r} logged in from {peer}")
        return token

    def user_of(self, token: str | None) -> str | None:
        """The operator of a valid token, or None (unknown or expired)."""
        if not token:
            return None
        got = self.tokens.get(token)
        if got is None:
            return None
        if self.clock() > got[1]:
            del self.tokens[token]
            return None
        return got[0]

    def logout(self, token: str | None) -> None:
        """Forget a token."""
        self.tokens.pop(token or "", None)
