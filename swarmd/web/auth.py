"""Who may use the console: two roles, each with its own credentials, never in the repository.

- `viewer`: watches (the page, the WebSocket, the geodetic lookup); `operator`: also commands
  and uploads.
- Credentials come from the environment (`SWARMD_WEB_VIEWER`, `SWARMD_WEB_OPERATOR`, each
  `user:password`) or a file (`--web-users FILE`, JSON `{"viewer": {"user": .., "password":
  ..}, "operator": {...}}`, either role may be left out; a file others can read is refused).
  docker compose passes the variables from `.env`. `swarmd demo` and `swarmd replay` make a
  one-off operator password when none is set and print it once.
- A wrong user and a wrong password get the same answer, after the same work (every
  credential is compared, in constant time, on digests). Failures are slowed per client
  address: after 3 in a row each attempt waits 2^(k-3) s (at most 30 s) and one attempt per
  address is judged at a time; a success, or 15 minutes without one, forgets them.
- A sign-in opens a session: a random token in an HttpOnly, SameSite=Strict cookie (the page's
  code cannot read it) and a CSRF token the page sends back on every command; 12 hours at
  most. The page never receives a password."""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from swarmd.errors import ConfigError

Role = Literal["viewer", "operator"]
ROLES: tuple[Role, ...] = ("viewer", "operator")
ENV = {"viewer": "SWARMD_WEB_VIEWER", "operator": "SWARMD_WEB_OPERATOR"}
SESSION_S = 12 * 3600.0
FREE_FAILURES = 3
MAX_DELAY_S = 30.0
FORGET_S = 15 * 60.0
MAX_SESSIONS = 1000


@dataclass(frozen=True, slots=True)
class User:
    name: str
    role: Role
    digest: bytes  # SHA-256 of the password: compared, never shown


def _user(role: Role, name: str, password: str, where: str) -> User:
    if not name or ":" in name or len(name) > 64:
        raise ConfigError(f"{where}: the user must be 1-64 characters without ':'")
    if len(password) < 8:
        raise ConfigError(f"{where}: the password must have at least 8 characters")
    return User(name, role, hashlib.sha256(password.encode()).digest())


def from_env(env: Mapping[str, str]) -> list[User]:
    """The users set by SWARMD_WEB_VIEWER / SWARMD_WEB_OPERATOR (`user:password`)."""
    users = []
    for role in ROLES:
        value = env.get(ENV[role])
        if value:
            name, sep, password = value.partition(":")
            if not sep:
                raise ConfigError(f"{ENV[role]}: must be user:password")
            users.append(_user(role, name, password, ENV[role]))
    return users


def from_file(path: Path) -> list[User]:
    """The users of a credentials file (see the module's docstring)."""
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--web-users: cannot read {str(path)!r}: {exc.strerror}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(
            f"--web-users: {path} can be read by others (mode {stat.filemode(mode)}): "
            f"chmod 600 {path}"
        )
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"--web-users: {path}: not JSON: {exc.msg} (line {exc.lineno})") from None
    if not isinstance(data, dict) or not set(data) <= set(ROLES) or not data:
        raise ConfigError(f"--web-users: {path}: must be an object with 'viewer' and/or 'operator'")
    users = []
    for role in ROLES:
        entry = data.get(role)
        if entry is None:
            continue
        where = f"--web-users: {path}: {role}"
        if not isinstance(entry, dict) or set(entry) != {"user", "password"}:
            raise ConfigError(f'{where}: must be {{"user": ..., "password": ...}}')
        if not isinstance(entry["user"], str) or not isinstance(entry["password"], str):
            raise ConfigError(f"{where}: user and password must be strings")
        users.append(_user(role, entry["user"], entry["password"], where))
    return users


def one_off(role: Role = "operator", name: str = "operator") -> tuple[User, str]:
    """A user with a fresh random password, and the password (to print once)."""
    password = secrets.token_urlsafe(12)
    return _user(role, name, password, "one-off"), password


@dataclass(slots=True)
class Session:
    user: str
    role: Role
    csrf: str
    expires: float


@dataclass(slots=True)
class _Failures:
    count: int = 0
    last: float = 0.0


@dataclass
class Gate:
    """Credentials checked, failures slowed, sessions kept. Time is handed in (`now`)."""

    users: list[User]
    sessions: dict[str, Session] = field(default_factory=dict)
    failures: dict[str, _Failures] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.users:
            raise ConfigError(
                "the console needs credentials: set SWARMD_WEB_VIEWER and/or SWARMD_WEB_OPERATOR "
                "(user:password) or --web-users FILE"
            )
        names = [u.name for u in self.users]
        if len(set(names)) != len(names):
            raise ConfigError("the console's viewer and operator must be different users")

    def check(self, name: str, password: str) -> User | None:
        """The user these credentials name, or None; the same work whichever part is wrong."""
        digest = hashlib.sha256(password.encode("utf-8", "replace")).digest()
        found = None
        for user in self.users:  # every one compared: no answer comes sooner for a bad name
            same_name = hmac.compare_digest(user.name.encode(), name.encode("utf-8", "replace"))
            same_password = hmac.compare_digest(user.digest, digest)
            if same_name and same_password:
                found = user
        return found

    def delay(self, client: str, now: float) -> float:
        """Seconds to wait before judging this client's next attempt."""
        f = self.failures.get(client)
        if f is None or now - f.last > FORGET_S:
            return 0.0
        extra = f.count - FREE_FAILURES
        return 0.0 if extra < 0 else min(2.0**extra, MAX_DELAY_S)

    def failed(self, client: str, now: float) -> None:
        f = self.failures.get(client)
        if f is None or now - f.last > FORGET_S:
            f = self.failures[client] = _Failures()
        f.count += 1
        f.last = now
        if len(self.failures) > 10 * MAX_SESSIONS:  # bounded: forget the oldest
            oldest = min(self.failures, key=lambda k: self.failures[k].last)
            del self.failures[oldest]

    def open(self, user: User, client: str, now: float) -> tuple[str, Session]:
        """A new session for `user` (its failures forgotten): its token and itself."""
        self.failures.pop(client, None)
        self._expire(now)
        if len(self.sessions) >= MAX_SESSIONS:
            oldest = min(self.sessions, key=lambda k: self.sessions[k].expires)
            del self.sessions[oldest]
        token = secrets.token_urlsafe(32)
        session = Session(user.name, user.role, secrets.token_urlsafe(32), now + SESSION_S)
        self.sessions[token] = session
        return token, session

    def session(self, token: str | None, now: float) -> Session | None:
        if not token:
            return None
        s = self.sessions.get(token)
        if s is None or s.expires <= now:
            self.sessions.pop(token, None)
            return None
        return s

    def close(self, token: str | None) -> None:
        if token:
            self.sessions.pop(token, None)

    def _expire(self, now: float) -> None:
        for token in [t for t, s in self.sessions.items() if s.expires <= now]:
            del self.sessions[token]


def users_of(path: str | None, env: Mapping[str, str] | None = None) -> list[User]:
    """The console's users: the file's if given, else the environment's."""
    return from_file(Path(path)) if path else from_env(os.environ if env is None else env)
