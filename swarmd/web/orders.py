"""The console's orders, read and carried out exactly as MQTT's are: the same readers
(swarmd.mqtt.inbound: one line per problem, led by its JSON path), the same callbacks into
the daemon (a `Control`), the same answers (CommandStatus, MissionStatus). A bad order is
answered and changes nothing that flies."""

from __future__ import annotations

import logging

from swarmd.daemon.outlet import Control
from swarmd.errors import CommandError, MissionError
from swarmd.mqtt.inbound import Rejection, read_command, read_mission, read_upload
from swarmd.mqtt.payloads import CommandStatus, MissionStatus

log = logging.getLogger(__name__)

PANEL_COMMANDS = ("start", "hold", "resume", "abort")
TROUBLE = "swarmd could not carry it out (see its log)"


def validate(body: bytes) -> list[str]:
    """A mission file's problems, one line each (none: it would be flown as it is)."""
    mission = read_mission(body)
    return mission if isinstance(mission, list) else []


def command(body: bytes, control: Control) -> CommandStatus:
    """A command from the console, carried out or refused with why."""
    order = read_command(body)
    if isinstance(order, str):
        return CommandStatus(command=None, state="rejected", error=f"command: {order}")
    where = {"sysid": order.sysid, "network": order.network}
    try:
        control.on_command(order)
    except CommandError as exc:
        log.warning("console command %s refused: %s", order.command, exc)
        return CommandStatus(
            command=order.command, state="rejected", error=f"command: {exc}", **where
        )
    except Exception:
        log.exception("console command %s failed", order.command)
        return CommandStatus(
            command=order.command, state="rejected", error=f"command: {TROUBLE}", **where
        )
    log.info("console command: %s", order.command)
    return CommandStatus(command=order.command, state="accepted", **where)


def upload(body: bytes, control: Control, accepted: set[str]) -> MissionStatus:
    """An upload from the console: its verdict, also said to every outlet (`control.say`)."""
    status = _verdict(body, control, accepted)
    control.say(status)
    return status


def _verdict(body: bytes, control: Control, accepted: set[str]) -> MissionStatus:
    got = read_upload(body)
    if got.id is not None and got.id in accepted:
        return MissionStatus(id=got.id, state="duplicate")
    if isinstance(got, Rejection):
        return MissionStatus(id=got.id, state="rejected", errors=got.problems)
    try:
        state = control.on_upload(got.id, got.mission)
    except MissionError as exc:
        return MissionStatus(id=got.id, state="rejected", errors=tuple(exc.problems))
    except Exception:
        log.exception("console upload %s failed", got.id)
        return MissionStatus(id=got.id, state="rejected", errors=(TROUBLE,))
    if state not in ("queued", "flying"):
        log.error("console upload %s: on_upload answered %r", got.id, state)
        return MissionStatus(id=got.id, state="rejected", errors=(TROUBLE,))
    accepted.add(got.id)
    log.info("console upload %s: %s", got.id, state)
    return MissionStatus(id=got.id, state="flying" if state == "flying" else "queued")
