"""Access control with zenoh's own features: user/password authentication and ACL rules.

A secured router (``motioncue router --secure --credentials FILE``) refuses sessions
without valid credentials (``transport/auth/usrpwd``) and denies ``put``/``delete`` on
``motioncue/*/legs/command`` to every user except the controller's: only the controller
may move the platform. The credentials file has one ``user:password`` per line (zenoh's
dictionary format); every user in it other than the controller users is restricted.
Clients pass ``--user`` and ``--password-file`` (or MOTIONCUE_ZENOH_USER /
MOTIONCUE_ZENOH_PASSWORD). deploy/README.md explains how an operator sets them up.
"""

from __future__ import annotations

import os
from pathlib import Path

from motioncue.errors import ConfigError

COMMAND_KEY = "motioncue/*/legs/command"


def read_users(credentials_file: str | Path) -> list[str]:
    """The user names of a ``user:password`` credentials file; errors name the file and line."""
    p = Path(credentials_file)
    try:
        lines = p.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read credentials file {p}: {exc}") from None
    users = []
    for i, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, pw = line.partition(":")
        if not sep or not user or not pw:
            raise ConfigError(f"{p}: line {i}: expected user:password")
        users.append(user)
    if not users:
        raise ConfigError(f"{p}: no users")
    return users


def access_control(users: list[str], controller_users: tuple[str, ...] = ("controller",)) -> dict:
    """The ACL: everything allowed, except leg commands from anyone but the controller."""
    missing = [u for u in controller_users if u not in users]
    if missing:
        raise ConfigError(f"controller user(s) {missing} are not in the credentials file")
    others = [u for u in users if u not in controller_users]
    acl = {"enabled": True, "default_permission": "allow", "rules": [], "subjects": [], "policies": []}
    if others:
        acl["rules"].append({"id": "no_leg_commands", "messages": ["put", "delete"], "flows": ["ingress"],
                             "permission": "deny", "key_exprs": [COMMAND_KEY]})
        acl["subjects"].append({"id": "not_controller", "usernames": others})
        acl["policies"].append({"rules": ["no_leg_commands"], "subjects": ["not_controller"]})
    return acl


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
