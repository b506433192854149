"""The errors swarmd raises on purpose. Catch ``SwarmdError`` at the edge (the CLI) to report them
without a traceback; wrap a library's error with ``raise ... from None``."""

from __future__ import annotations

from collections.abc import Sequence


class SwarmdError(Exception):
    """Base of every error swarmd raises on purpose."""


class MissionError(SwarmdError):
    """A mission that cannot be read, parsed or validated; ``problems`` holds one line each."""

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems: list[str] = list(problems)
        self.source = source
        where = f" {source}" if source else ""
        count = len(self.problems)
        head = f"invalid mission{where}: {count} problem{'s' if count != 1 else ''}"
        super().__init__("\n  ".join([head, *self.problems]))


class LinkError(SwarmdError):
    """A MAVLink or MQTT link that cannot be opened or broke."""


class ConfigError(SwarmdError):
    """Settings (CLI flags, environment) that are missing or inconsistent."""


class CommandError(SwarmdError):
    """An operator's command that cannot be carried out as asked; the message says why."""


class StudyError(MissionError):
    """A sweep's study file that cannot be read or validated; ``problems`` holds one line each,
    led by the JSON path of the problem (a MissionError, so the CLI reports it the same way)."""

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems = list(problems)
        self.source = source
        where = f" {source}" if source else ""
        count = len(self.problems)
        head = f"invalid study{where}: {count} problem{'s' if count != 1 else ''}"
        SwarmdError.__init__(self, "\n  ".join([head, *self.problems]))
