"""The console's gate: credentials from the environment or a private file, sessions that
expire, failures slowed per address."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarmd.errors import ConfigError
from swarmd.web.auth import FORGET_S, SESSION_S, Gate, _user, from_env, from_file


def test_credentials_from_the_environment() -> None:
    users = from_env(
        {"SWARMD_WEB_VIEWER": "bob:viewer-pass", "SWARMD_WEB_OPERATOR": "ada:op-pass-1"}
    )
    assert [(u.name, u.role) for u in users] == [("bob", "viewer"), ("ada", "operator")]
    with pytest.raises(ConfigError, match="SWARMD_WEB_OPERATOR: must be user:password"):
        from_env({"SWARMD_WEB_OPERATOR": "ada"})
    with pytest.raises(ConfigError, match="at least 8 characters"):
        from_env({"SWARMD_WEB_VIEWER": "bob:short"})


def test_no_credentials_no_console() -> None:
    with pytest.raises(ConfigError, match="SWARMD_WEB_VIEWER and/or SWARMD_WEB_OPERATOR"):
        Gate([])


def test_a_credentials_file_others_can_read_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "users.json"
    path.write_text(json.dumps({"operator": {"user": "ada", "password": "op-password"}}))
    path.chmod(0o644)
    with pytest.raises(ConfigError, match="can be read by others"):
        from_file(path)
    path.chmod(0o600)
    assert [u.role for u in from_file(path)] == ["operator"]
    path.write_text(json.dumps({"admin": {"user": "x", "password": "yyyyyyyy"}}))
    with pytest.raises(ConfigError, match="'viewer' and/or 'operator'"):
        from_file(path)


def test_a_user_is_found_only_by_both_name_and_password() -> None:
    gate = Gate(
        [_user("operator", "ada", "op-password", "t"), _user("viewer", "bob", "vw-password", "t")]
    )
    assert gate.check("ada", "op-password") is not None
    assert gate.check("ada", "vw-password") is None  # another user's password
    assert gate.check("bob", "op-password") is None
    assert gate.check("", "") is None


def test_sessions_expire_and_close() -> None:
    gate = Gate([_user("viewer", "bob", "vw-password", "t")])
    user = gate.check("bob", "vw-password")
    assert user is not None
    token, s = gate.open(user, "1.2.3.4", now=0.0)
    assert gate.session(token, SESSION_S - 1) is s
    assert gate.session(token, SESSION_S) is None
    token, _ = gate.open(user, "1.2.3.4", now=0.0)
    gate.close(token)
    assert gate.session(token, 1.0) is None
    assert gate.session("forged", 1.0) is None


def test_failures_are_slowed_per_address_and_forgotten() -> None:
    gate = Gate([_user("viewer", "bob", "vw-password", "t")])
    for _ in range(5):
        gate.failed("10.0.0.1", now=100.0)
    assert gate.delay("10.0.0.1", 100.0) == 4.0
    assert gate.delay("10.0.0.2", 100.0) == 0.0  # another address
    assert gate.delay("10.0.0.1", 100.0 + FORGET_S + 1) == 0.0
    for _ in range(50):
        gate.failed("10.0.0.3", now=0.0)
    assert gate.delay("10.0.0.3", 0.0) == 30.0  # capped
