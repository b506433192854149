"""What the fleet's vehicles hear and do not handle, kept for the whole process, one instance
shared by every vehicle (handed to each `SimVehicle` by the fleet host).

A ground station's ordinary traffic (FILE_TRANSFER_PROTOCOL, REQUEST_DATA_STREAM, ...) is a
well-formed message of a type the simulated autopilot does not implement: it is counted per
type, said once at INFO for the whole fleet, and reported in the stats (`unhandled[TYPE]=n`).
What is really suspicious, frames that do not decode or whose signature is refused, is warned
once per source address (a bounded number of them: the sender of hostile input picks its
address), and counted per vehicle as before (`parse_errors`, `bad_signatures`).
"""

from __future__ import annotations

import logging
from collections import Counter

Addr = tuple[str, int]

log = logging.getLogger(__name__)

MAX_SOURCES = 64  # sources named in a warning; beyond them, one more warning says so


class Traffic:
    """Counts of the inbound messages no vehicle handles, and the sources warned about."""

    def __init__(self, max_sources: int = MAX_SOURCES) -> None:
        self.unhandled: Counter[str] = Counter()
        self._max_sources = max_sources
        self._warned: set[tuple[str, Addr]] = set()  # (what, source)
        self._overflow_said = False

    def unhandled_message(self, kind: str, sender: Addr) -> None:
        """A well-formed `kind` message that the vehicles do not handle: counted."""
        if kind not in self.unhandled:
            log.info(
                "%s (first from %s:%d) is not handled by the simulated vehicles: counted, "
                "not answered (unhandled[%s] in the stats)",
                kind,
                *sender,
                kind,
            )
        self.unhandled[kind] += 1

    def malformed(self, sender: Addr, errors: int, bad_signatures: int) -> None:
        """`errors` undecodable frames and `bad_signatures` refused ones from `sender`:
        warned once per source and kind of fault."""
        if errors:
            self._warn_once("undecodable MAVLink", sender, "parse_errors")
        if bad_signatures:
            self._warn_once("wrongly signed or unsigned", sender, "bad_signatures")

    def _warn_once(self, what: str, sender: Addr, counter: str) -> None:
        key = (what, sender)
        if key in self._warned:
            return
        if len(self._warned) >= self._max_sources:
            if not self._overflow_said:
                self._overflow_said = True
                log.warning(
                    "suspicious frames from more than %d sources: no further source is named "
                    "(all are still counted)",
                    self._max_sources,
                )
            return
        self._warned.add(key)
        log.warning(
            "%s frames from %s:%d, dropped (counted in %s; said once per source)",
            what,
            *sender,
            counter,
        )

    def report(self) -> dict[str, int]:
        """`unhandled[TYPE]` -> count, by type name."""
        return {f"unhandled[{kind}]": n for kind, n in sorted(self.unhandled.items())}
