"""swarmd's own frames (255/191) carry one MAVLink sequence per destination: each vehicle's
address and each ground station sees consecutive numbers, however swarmd's traffic is split
between them (a receiver counts every gap as loss: MAVProxy showed 9.1 % for a counter shared
by every destination). Checked by pymavlink's own parser on what the transport sent, on a link
alone (signed and unsigned, past the wrap at 256) and on a whole daemon's run."""

from __future__ import annotations

import asyncio
from collections import defaultdict
from itertools import pairwise
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as dialect  # type: ignore[import-untyped]

from swarmd import mavlink as mav
from swarmd.clock import Clock
from swarmd.daemon import protocol
from swarmd.daemon.link import COMPID, SYSID, MavlinkLink
from swarmd.daemon.router import Router
from swarmd.daemon.transport import Addr, Datagram, MemoryTransport
from tests.fakes import GCS_ADDR, Harness
from tests.integration.small import small_mission

VEHICLES: list[Addr] = [("10.0.0.1", 14600 + k) for k in range(4)]
STATIONS: tuple[Addr, ...] = (("127.0.0.1", 14550), ("127.0.0.2", 14550))


def own_sequences(sent: list[Datagram], key: bytes | None = None) -> dict[Addr, list[int]]:
    """Per destination, the sequence numbers of swarmd's own frames (255/191), as pymavlink
    parses them (verifying signatures when `key` is given)."""
    out: dict[Addr, list[int]] = defaultdict(list)
    parsers: dict[Addr, Any] = {}
    for d in sent:
        parser = parsers.get(d.addr)
        if parser is None:
            parser = parsers[d.addr] = dialect.MAVLink(None)
            if key is not None:
                parser.signing.secret_key = key
        for msg in parser.parse_buffer(d.data) or []:
            assert msg.get_type() != "BAD_DATA", msg
            if (msg.get_srcSystem(), msg.get_srcComponent()) == (SYSID, COMPID):
                out[d.addr].append(msg.get_seq())
    return out


def gaps(seqs: list[int]) -> int:
    return sum((b - a) % 256 != 1 for a, b in pairwise(seqs))


@pytest.mark.parametrize("key", [None, mav.signing_key("sequence")])
def test_every_destination_sees_consecutive_sequence_numbers(key: bytes | None) -> None:
    transport = MemoryTransport()
    link = MavlinkLink(transport, 1, Clock(), key=key, router=Router(STATIONS, 1))
    beat = protocol.heartbeat()

    async def main() -> None:
        async with link:
            for k in range(400):  # past the wrap at 256, for every destination
                # the stream to a changing part of the fleet, as vehicles come and go
                to = [a for j, a in enumerate(VEHICLES) if (k + j) % 3 != 0]
                n = len(to)
                sysids = [VEHICLES.index(a) + 1 for a in to]
                link.send_setpoints(0, to, sysids, k, np.ones(n), np.zeros(n), np.zeros(n))
                if k % 10 == 0:
                    for a in VEHICLES:
                        link.send(0, a, beat)
                    link.send_gcs_message(0, beat)
                if k % 7 == 0:
                    link.send(0, VEHICLES[1], protocol.command_long(protocol.set_mode(4), 2, 0))
                    link.send_gcs_message(0, mav.build("STATUSTEXT", severity=6, text="x"))

    asyncio.run(main())
    seqs = own_sequences(transport.sent, key)
    assert set(seqs) == {*VEHICLES, *STATIONS}
    assert all(len(s) > 256 for a, s in seqs.items() if a in VEHICLES)
    assert {a: gaps(s) for a, s in seqs.items()} == dict.fromkeys(seqs, 0)


def test_over_a_daemon_run_no_receiver_sees_a_gap_in_swarmds_own_frames(
    daemon_harness: type[Harness],
) -> None:
    async def script(h: Harness) -> None:
        await h.sleep(3.0)
        h.daemon.stop("test: enough", land=False)

    h = daemon_harness(small_mission("first", 120.0), gcs=(GCS_ADDR,)).fly(script)
    seqs = own_sequences(h.transport.sent)
    assert set(seqs) == {GCS_ADDR, *(v.addr for v in h.fleet.vehicles)}
    assert len(seqs[GCS_ADDR]) >= 3  # heartbeats and texts: the GCS gets a part of it
    assert all(len(seqs[v.addr]) > 30 for v in h.fleet.vehicles)
    assert {a: gaps(s) for a, s in seqs.items()} == dict.fromkeys(seqs, 0)
