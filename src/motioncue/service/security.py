"""Access control with zenoh's own features: user/password authentication and an ACL allow-list.

A secured router (``motioncue router --secure --credentials FILE``, or a zenoh config with
the same ``access_control`` section: deploy/zenoh/router-secure.json5,
deploy/zenoh/motion-host-secure.json5) refuses sessions without valid credentials
(``transport/auth/usrpwd``) and applies an allow-list (:func:`access_control`): everything
is denied unless allowed; every session may subscribe, query, declare liveliness tokens,
receive everything, and put or delete on motioncue's data keys (:data:`DATA_KEY_SUFFIXES`);
only the controller's user(s) may put or delete on ``motioncue/*/legs/command``, whoever
else is in the credentials file. An allow-list also refuses puts on wildcard keys such as
``motioncue/**``: zenoh delivers those to every matching subscriber, so they reach the leg
commands' subscribers, and a deny rule on ``motioncue/*/legs/command`` does not match them
(zenoh's ACL checks which rule keys *include* the put's key). The credentials file has one
``user:password`` per line (zenoh's dictionary format). Clients pass ``--user`` and
``--password-file`` (or MOTIONCUE_ZENOH_USER / MOTIONCUE_ZENOH_PASSWORD). deploy/README.md
explains how an operator sets them up.
"""

from __future__ import annotations

import os
from pathlib import Path

from motioncue.errors import ConfigError

COMMAND_KEY = "motioncue/*/legs/command"
#: the controller's own pacing report: only a controller user may put it too (an operator reads it)
CONTROLLER_STATUS_KEY = "motioncue/*/controller/status"


def read_users(credentials_file: str | Path) -> list[str]:
    """The users of a credentials file, checked as zenoh's usrpwd dictionary reader parses it.

    Zenoh reads every non-empty line as ``user:password`` (split at the first ``:``, both
    trimmed, neither empty) and knows no comments: a ``#`` line is refused here, because
    zenoh would refuse the file (no ``:``) or take ``# text`` for a user name.

    Parameters
    ----------
    credentials_file : str or Path
        The dictionary file.

    Returns
    -------
    list of str
        User names, in file order.

    Raises
    ------
    ConfigError
        Unreadable file, a malformed or comment line (with its number), a user given twice,
        or no user at all.
    """
    return list(read_credentials(credentials_file))


def read_credentials(credentials_file: str | Path) -> dict[str, str]:
    """User -> password of a ``user:password`` file, read and checked as :func:`read_users` does.

    The console's operators file (``motioncue console --operators FILE``) has this format too.

    Raises
    ------
    ConfigError
        As :func:`read_users`.
    """
    p = Path(credentials_file)
    try:
        lines = p.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read credentials file {p}: {exc}") from None
    users: dict[str, str] = {}
    for i, line in enumerate(lines, 1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            raise ConfigError(f"{p}: line {i}: comments are not allowed (zenoh reads every non-empty line "
                              "as user:password)")
        user, sep, pw = line.partition(":")
        user, pw = user.strip(), pw.strip()
        if not sep or not user or not pw:
            raise ConfigError(f"{p}: line {i}: expected user:password")
        if user in users:
            raise ConfigError(f"{p}: line {i}: user {user!r} given twice")
        users[user] = pw
    if not users:
        raise ConfigError(f"{p}: no users")
    return users


#: Keys (after ``motioncue/{rig}/``) every authenticated session may put or delete on: all
#: of motioncue's data keys except ``legs/command``. tests/test_security.py checks that this
#: list covers every key of :class:`motioncue.transport.Keys`.
DATA_KEY_SUFFIXES = ("aircraft/state", "aircraft/effect_inputs", "aircraft/forecast", "platform/pose_target", "legs/target",
                     "legs/measured", "estop", "config/washout", "config/washout/status", "config/effects",
                     "config/effects/status", "sync/period_done", "source/status")
_DECLARATIONS = ["declare_subscriber", "declare_queryable", "query", "reply", "liveliness_token",
                 "liveliness_query", "declare_liveliness_subscriber"]


def access_control(users: list[str], controller_users: tuple[str, ...] = ("controller",)) -> dict:
    """The zenoh ``access_control`` section of a secured router: the leg-command allow-list.

    Parameters
    ----------
    users : list of str
        The users of the credentials file (:func:`read_users`); each controller user must be
        among them. Other users need no mention: whoever is not a controller user may not
        command legs.
    controller_users : tuple of str
        The users allowed to put or delete on ``motioncue/*/legs/command``.

    Returns
    -------
    dict
        ``enabled``, ``default_permission: "deny"``, ``rules``, ``subjects`` and ``policies``,
        as zenoh's config expects them (the same as deploy/zenoh/router-secure.json5 for the
        default controller user).

    Raises
    ------
    ConfigError
        A controller user missing from ``users``, or no controller user at all.
    """
    if not controller_users:
        raise ConfigError("at least one controller user is needed (--controller-user)")
    missing = [u for u in controller_users if u not in users]
    if missing:
        raise ConfigError(f"controller user(s) {missing} are not in the credentials file")
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {"id": "declarations_and_queries", "permission": "allow", "flows": ["ingress", "egress"],
             "messages": list(_DECLARATIONS), "key_exprs": ["**"]},
            {"id": "delivery", "permission": "allow", "flows": ["egress"], "messages": ["put", "delete"],
             "key_exprs": ["**"]},
            {"id": "data_keys", "permission": "allow", "flows": ["ingress"], "messages": ["put", "delete"],
             "key_exprs": [f"motioncue/*/{k}" for k in DATA_KEY_SUFFIXES]},
            {"id": "leg_commands", "permission": "allow", "flows": ["ingress"], "messages": ["put", "delete"],
             "key_exprs": [COMMAND_KEY, CONTROLLER_STATUS_KEY]},
        ],
        "subjects": [{"id": "anyone"}, {"id": "controller", "usernames": list(controller_users)}],
        "policies": [{"rules": ["declarations_and_queries", "delivery", "data_keys"], "subjects": ["anyone"]},
                     {"rules": ["leg_commands"], "subjects": ["controller"]}],
    }


def credentials_from(user: str | None, password_file: str | None) -> tuple[str | None, str | None]:
    """Client credentials from options, else from MOTIONCUE_ZENOH_USER / MOTIONCUE_ZENOH_PASSWORD."""
    user = user or os.environ.get("MOTIONCUE_ZENOH_USER")
    password = None
    if password_file:
        try:
            password = Path(password_file).read_text().strip()
        except OSError as exc:
            raise ConfigError(f"cannot read password file {password_file}: {exc}") from None
    password = password or os.environ.get("MOTIONCUE_ZENOH_PASSWORD")
    if (user is None) != (password is None):
        raise ConfigError("give both a user and a password (or neither)")
    return user, password


def session_auth(user: str | None, password_file: str | None) -> dict:
    """The ``auth`` keywords of :func:`~motioncue.service.transport.open_session` for these options (empty: no login)."""
    u, pw = credentials_from(user, password_file)
    return {"user": u, "password": pw} if u is not None else {}
