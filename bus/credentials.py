"""A deployment's identities: one user name and password per service role and per person,
which the router checks (Zenoh ``transport/auth/usrpwd``) before it lets a process join.

`tabletalk up` creates them on first start under the state folder (``auth/``, mode 0700;
its files 0600), and `tabletalk user add NAME` adds a person. A process finds its own in
the folder named by ``TABLETALK_AUTH`` under the identity ``TABLETALK_IDENTITY`` (the
supervisor sets both for each child); a command run by hand on the deployment's machine
uses the folder `up` made when it names that deployment's router, as the operator (``admin``)
or, for `ask`/`tui --user NAME`, as that person if they have credentials of their own.

Zenoh's router reads a plain ``user:password`` dictionary file: the passwords are random
(128 bits) and only the folder's owner can read them, but they are not hashed.
"""

from __future__ import annotations

import os
import secrets
import time
from pathlib import Path

import msgspec
import platformdirs

from bus import keys

AUTH_ENV = "TABLETALK_AUTH"
IDENTITY_ENV = "TABLETALK_IDENTITY"
CREDENTIALS_FILE = "credentials.json"
DICTIONARY_FILE = "dictionary.txt"
ADMIN = "admin"  # the operator: every key (CLI, doctor, benches)
ROUTER = "router"  # joins nobody (it is the bus); its identity is never sent
ROLES = (ROUTER, "sim", "model", "profiles", "assistant", "recorder", ADMIN)
PASSWORD_BYTES = 16
WAIT_FOR_ROUTER_S = 60.0
WAIT_POLL_S = 0.2


class CredentialsError(ValueError):
    """A deployment's credentials are missing, unreadable or do not name this identity."""


class Deployment(msgspec.Struct, forbid_unknown_fields=True):
    """Everything the router needs to admit processes, and each process its password."""

    router: str  # the endpoint of the router these credentials belong to
    roles: dict[str, str]  # role -> password
    people: dict[str, str] = {}  # person -> password

    def password(self, identity: str) -> str:
        found = self.roles.get(identity) or self.people.get(identity)
        if not found:
            raise CredentialsError(
                f"no credentials for {identity!r} in this deployment (roles: "
                f"{', '.join(sorted(self.roles))}; people: {', '.join(sorted(self.people)) or '-'};"
                " add a person with `tabletalk user add NAME`)"
            )
        return found


def default_folder() -> Path:
    """Where `tabletalk up` keeps the deployment's credentials (platformdirs' user data)."""
    return Path(platformdirs.user_data_dir("tabletalk")) / "auth"


def folder_from_env() -> Path | None:
    """``TABLETALK_AUTH`` when set (``off``: none), else None."""
    value = os.environ.get(AUTH_ENV, "")
    return None if not value or value == "off" else Path(value)


def load(folder: Path) -> Deployment | None:
    """The deployment in ``folder``, or None where there is none."""
    path = folder / CREDENTIALS_FILE
    if not path.is_file():
        return None
    try:
        return msgspec.json.decode(path.read_bytes(), type=Deployment)
    except (msgspec.DecodeError, msgspec.ValidationError) as error:
        raise CredentialsError(f"cannot read {path}: {error}") from None


def wait_for(folder: Path) -> Deployment:
    """``folder``'s deployment; a service started beside the router that makes it (compose)
    waits up to WAIT_FOR_ROUTER_S for it, anything else fails at once."""
    deadline = time.monotonic() + (WAIT_FOR_ROUTER_S if os.environ.get(IDENTITY_ENV) else 0)
    while (deployment := load(folder)) is None:
        if time.monotonic() >= deadline:
            raise CredentialsError(
                f"{AUTH_ENV}={folder} holds no {CREDENTIALS_FILE} (`tabletalk up` or the "
                "router makes it on first start)"
            )
        time.sleep(WAIT_POLL_S)
    return deployment


def ensure(folder: Path, router: str) -> Deployment:
    """The deployment in ``folder`` for ``router``, made on first use (every role gets a
    fresh password); its dictionary file is rewritten to match."""
    deployment = load(folder) or Deployment(router=router, roles={})
    for role in ROLES:
        deployment.roles.setdefault(role, _password())
    deployment.router = router
    write(folder, deployment)
    return deployment


def add_person(folder: Path, name: str) -> tuple[Deployment, bool]:
    """``name`` can join as themself; False when they already could (password kept)."""
    keys.assistant(name, "in")  # the same rule as every user name: raises ValueError
    deployment = load(folder)
    if deployment is None:
        raise CredentialsError(f"no deployment in {folder}: start it once with `tabletalk up`")
    if name in deployment.roles:
        raise CredentialsError(f"{name!r} is a service role, not a person")
    added = name not in deployment.people
    if added:
        deployment.people[name] = _password()
        write(folder, deployment)
    return deployment, added


def _password() -> str:
    return secrets.token_hex(PASSWORD_BYTES)


def write(folder: Path, deployment: Deployment) -> None:
    """``deployment`` as ``folder``'s credentials (also one person's, for their machine):
    both files, each written whole (a temp file renamed over it), readable by the owner
    only."""
    folder.mkdir(parents=True, exist_ok=True)
    folder.chmod(0o700)
    lines = [f"{u}:{p}" for u, p in {**deployment.roles, **deployment.people}.items()]
    for name, data in (
        (CREDENTIALS_FILE, msgspec.json.format(msgspec.json.encode(deployment))),
        (DICTIONARY_FILE, ("\n".join(lines) + "\n").encode()),
    ):
        temp = folder / f".{name}.tmp"
        fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as out:
            out.write(data)
        os.replace(temp, folder / name)
