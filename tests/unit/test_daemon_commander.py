"""The command protocol as the daemon runs it: COMMAND_LONG, await its COMMAND_ACK, resend with
the confirmation counted up, keep waiting through IN_PROGRESS, take only the ack of the vehicle
and command asked. A fake link records what is sent and answers from a script, through the same
hook the Roster calls (`Commander.on_ack`)."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import TypeVar

import pytest

from swarmd import mavlink as mav
from swarmd.daemon import commander as commander_mod
from swarmd.daemon import protocol
from swarmd.daemon.commander import NO_ACK, Commander, result_name

ACCEPTED = mav.const("MAV_RESULT_ACCEPTED")
DENIED = mav.const("MAV_RESULT_DENIED")
FAILED = mav.const("MAV_RESULT_FAILED")
IN_PROGRESS = mav.const("MAV_RESULT_IN_PROGRESS")
TEMPORARILY_REJECTED = mav.const("MAV_RESULT_TEMPORARILY_REJECTED")
ARM = protocol.arm()
TAKEOFF = protocol.takeoff(520.0)

Ack = tuple[int, int, int]  # (fleet index, command, result) as the Roster hands it on
Script = Callable[[int, int], list[Ack]]  # (index, confirmation) -> acks to send back
T = TypeVar("T")


def sysid_of(index: int) -> int:
    return 10 + index


@dataclass
class FakeLink:
    """Records every COMMAND_LONG; after each, a task answers with the acks `script` gives."""

    script: Script
    sent: list[tuple[int, dict[str, object]]] = field(default_factory=list)
    commander: Commander | None = None
    _tasks: set[asyncio.Task[None]] = field(default_factory=set)

    def send(self, index: int, msg: mav.Message) -> None:
        assert msg.get_type() == "COMMAND_LONG"
        f = mav.fields(msg)
        self.sent.append((index, f))
        acks = self.script(index, int(str(f["confirmation"])))
        task = asyncio.get_running_loop().create_task(self._answer(acks))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _answer(self, acks: list[Ack]) -> None:
        for index, command, result in acks:
            await asyncio.sleep(0)  # each ack its own datagram, after the send returned
            assert self.commander is not None
            self.commander.on_ack(index, command, result)

    def confirmations(self, index: int = 0) -> list[int]:
        return [int(str(f["confirmation"])) for i, f in self.sent if i == index]


def run(script: Script, body: Callable[[Commander, FakeLink], Awaitable[T]]) -> T:
    """`body` run against a Commander whose link answers from `script`."""

    async def main() -> T:
        link = FakeLink(script)
        cmdr = Commander(link.send, sysid_of)
        link.commander = cmdr
        return await body(cmdr, link)

    return asyncio.run(main())


@pytest.fixture
def short_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(commander_mod, "ACK_TIMEOUT", 0.02)


@pytest.fixture
def long_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    """For tests whose answers all come at once: a timeout no scheduling delay can reach."""
    monkeypatch.setattr(commander_mod, "ACK_TIMEOUT", 30.0)


def answer(result: int, on_try: int = 0, command: int = ARM.command) -> Script:
    return lambda i, c: [(i, command, result)] if c == on_try else []


@pytest.mark.usefixtures("long_timeout")
@pytest.mark.parametrize("result", [ACCEPTED, DENIED, TEMPORARILY_REJECTED, FAILED])
def test_a_final_result_on_the_first_try_returns_at_once(result: int) -> None:
    async def body(
        cmdr: Commander, link: FakeLink
    ) -> tuple[int, list[tuple[int, dict[str, object]]]]:
        return await cmdr.run(2, ARM), link.sent

    got, sent = run(answer(result), body)
    assert got == result
    assert len(sent) == 1
    index, f = sent[0]
    assert index == 2
    assert (f["target_system"], f["target_component"]) == (sysid_of(2), protocol.AUTOPILOT)
    assert (f["command"], f["confirmation"]) == (ARM.command, 0)
    assert f["param1"] == 1.0  # arm


@pytest.mark.usefixtures("short_timeout")
def test_no_answer_is_resent_with_confirmation_counted_then_no_ack() -> None:
    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, FakeLink]:
        return await cmdr.run(0, TAKEOFF), link

    got, link = run(lambda i, c: [], body)
    assert got == NO_ACK
    assert link.confirmations(0) == [0, 1, 2]
    assert len(link.sent) == commander_mod.TRIES
    for _, f in link.sent:  # the same command each time
        assert (f["command"], f["target_system"], f["param7"]) == (TAKEOFF.command, 10, 520.0)


@pytest.mark.usefixtures("short_timeout")
def test_an_answer_to_a_retry_is_taken() -> None:
    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, FakeLink]:
        return await cmdr.run(0, ARM), link

    got, link = run(answer(ACCEPTED, on_try=2), body)
    assert got == ACCEPTED
    assert link.confirmations(0) == [0, 1, 2]


@pytest.mark.usefixtures("long_timeout")
def test_in_progress_keeps_waiting_for_the_final_result() -> None:
    progress = [(0, ARM.command, IN_PROGRESS)] * 3

    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, FakeLink]:
        return await cmdr.run(0, ARM), link

    got, link = run(lambda i, c: [*progress, (0, ARM.command, FAILED)], body)
    assert got == FAILED
    assert link.confirmations(0) == [0]  # not resent while in progress


@pytest.mark.usefixtures("short_timeout")
def test_in_progress_alone_is_never_the_result() -> None:
    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, FakeLink]:
        return await cmdr.run(0, ARM), link

    got, _ = run(lambda i, c: [(0, ARM.command, IN_PROGRESS)], body)
    assert got == NO_ACK


@pytest.mark.usefixtures("short_timeout")
def test_acks_for_another_vehicle_or_command_are_not_taken() -> None:
    def script(index: int, confirmation: int) -> list[Ack]:
        return [
            (index + 1, ARM.command, DENIED),  # another vehicle's ack of the same command
            (index, TAKEOFF.command, DENIED),  # this vehicle's ack of another command
        ]

    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, FakeLink]:
        return await cmdr.run(0, ARM), link

    got, link = run(script, body)
    assert got == NO_ACK
    assert link.confirmations(0) == [0, 1, 2]


@pytest.mark.usefixtures("long_timeout")
def test_the_right_ack_is_found_among_others() -> None:
    def script(index: int, confirmation: int) -> list[Ack]:
        return [(index + 1, ARM.command, DENIED), (index, TAKEOFF.command, FAILED),
                (index, ARM.command, ACCEPTED)]  # fmt: skip

    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, FakeLink]:
        return await cmdr.run(0, ARM), link

    got, link = run(script, body)
    assert got == ACCEPTED
    assert link.confirmations(0) == [0]


@pytest.mark.usefixtures("long_timeout")
def test_vehicles_and_commands_in_flight_at_once_get_their_own_acks() -> None:
    results = {(0, ARM.command): DENIED, (1, ARM.command): ACCEPTED, (0, TAKEOFF.command): FAILED}

    def script(index: int, confirmation: int) -> list[Ack]:
        # Every ack in flight is sent to everyone's hook; each run must pick its own.
        return [(i, c, r) for (i, c), r in results.items()]

    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, int, int]:
        a, b, c = await asyncio.gather(cmdr.run(0, ARM), cmdr.run(1, ARM), cmdr.run(0, TAKEOFF))
        return a, b, c

    assert run(script, body) == (DENIED, ACCEPTED, FAILED)


@pytest.mark.usefixtures("long_timeout")
def test_a_stale_ack_does_not_answer_a_later_command() -> None:
    async def body(cmdr: Commander, link: FakeLink) -> tuple[int, int, FakeLink]:
        first = await cmdr.run(0, ARM)
        cmdr.on_ack(0, ARM.command, DENIED)  # a duplicate of the first answer, arriving late
        link.script = answer(ACCEPTED)
        second = await cmdr.run(0, ARM)
        return first, second, link

    first, second, link = run(answer(TEMPORARILY_REJECTED), body)
    assert (first, second) == (TEMPORARILY_REJECTED, ACCEPTED)
    assert link.confirmations(0) == [0, 0]


def test_an_ack_nobody_waits_for_is_ignored() -> None:
    cmdr = Commander(lambda i, m: None, sysid_of)
    cmdr.on_ack(3, ARM.command, ACCEPTED)  # no exception, no state to leak


@pytest.mark.parametrize(
    ("result", "name"),
    [(NO_ACK, "no ack"), (ACCEPTED, "ACCEPTED"), (DENIED, "DENIED"),
     (IN_PROGRESS, "IN_PROGRESS"), (TEMPORARILY_REJECTED, "TEMPORARILY_REJECTED")],
)  # fmt: skip
def test_result_names(result: int, name: str) -> None:
    assert result_name(result) == name
