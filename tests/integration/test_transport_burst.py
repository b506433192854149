"""UdpTransport on 127.0.0.1: the datagrams waiting on a socket are read in one burst, in the
order they were sent, none lost; a buffered send reaches its peer."""

from __future__ import annotations

import asyncio
import socket

import pytest

from swarmd.daemon.transport import MAX_BURST, Addr, UdpTransport

pytestmark = pytest.mark.integration
N = min(300, MAX_BURST)


def test_waiting_datagrams_come_in_one_burst_in_order() -> None:
    async def run() -> tuple[list[list[tuple[bytes, Addr]]], bytes]:
        bursts: list[list[tuple[bytes, Addr]]] = []
        transport = UdpTransport(("127.0.0.1", 0))
        await transport.open(1, lambda net, burst: bursts.append(burst), lambda: None)
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(5.0)
        try:
            port = transport.ports[0]
            for k in range(N):  # all sent before the loop runs: all waiting at once
                peer.sendto(k.to_bytes(2, "little"), ("127.0.0.1", port))
            for _ in range(200):
                if sum(len(b) for b in bursts) >= N:
                    break
                await asyncio.sleep(0.01)
            transport.sendto(0, b"back", peer.getsockname(), buffered=True)
            back = await asyncio.get_running_loop().run_in_executor(None, peer.recv, 16)
        finally:
            transport.close()
            peer.close()
        return bursts, back

    bursts, back = asyncio.run(run())
    got = [int.from_bytes(d, "little") for b in bursts for d, _ in b]
    assert got == list(range(N))
    assert len(bursts) == 1
    assert back == b"back"
