"""Link impairment and process death as pure functions (sim_autopilot.faults): the fate of a
datagram through a chain of channels, which channels act on a link when, and who is dead."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_autopilot.cli import link_faults
from sim_autopilot.faults import (
    BOOT,
    Channel,
    Death,
    Delay,
    Impairment,
    channels,
    dead,
    fates,
    link_rng,
    schedule,
    silent,
)
from sim_autopilot.fleet import FleetHost
from sim_autopilot.transport import UdpEndpoint
from swarmd.mission import mission_from_data

unit = st.floats(0, 1, allow_nan=False)
ms = st.floats(0, 2.0, allow_nan=False)
seeds = st.integers(0, 2**32)


@st.composite
def delays(draw: st.DrawFn, jitter: bool = True) -> Delay:
    mean = draw(ms)
    spread = draw(st.floats(0, mean)) if jitter else 0.0
    return Delay(mean, spread, draw(st.sampled_from(["normal", "uniform"])))


@st.composite
def chains(
    draw: st.DrawFn, loss: st.SearchStrategy[float] = unit, jitter: bool = True
) -> list[Channel]:
    n = draw(st.integers(0, 4))
    return [Channel(draw(loss), draw(delays(jitter)), draw(st.floats(0, 0.5))) for _ in range(n)]


@given(chains(loss=st.just(0.0)), seeds)
def test_without_loss_every_datagram_is_delivered_at_least_once(
    chain: list[Channel], seed: int
) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(20):
        assert len(fates(rng, chain)) >= 1  # duplication never loses a datagram


@given(chains(), seeds)
def test_a_channel_losing_everything_loses_everything(chain: list[Channel], seed: int) -> None:
    rng = np.random.default_rng(seed)
    at = seed % (len(chain) + 1)
    lossy = [*chain[:at], Channel(loss=1.0), *chain[at:]]
    assert all(fates(rng, lossy) == () for _ in range(20))


@given(st.lists(delays(jitter=False), max_size=4), seeds)
def test_a_clean_chain_passes_each_datagram_once_after_the_sum_of_the_means(
    chain_delays: list[Delay], seed: int
) -> None:
    rng = np.random.default_rng(seed)
    chain = [Channel(delay=d) for d in chain_delays]
    expected = math.fsum(d.mean for d in chain_delays)
    for _ in range(10):
        (delay,) = fates(rng, chain)
        assert delay == pytest.approx(expected)


@given(chains(jitter=False), seeds, st.lists(st.floats(0, 100), min_size=2, max_size=30))
def test_without_jitter_the_order_sent_is_the_order_delivered(
    chain: list[Channel], seed: int, gaps: list[float]
) -> None:
    """Every copy of every datagram has the same delay, so arrival = send time + a constant."""
    rng = np.random.default_rng(seed)
    sent = np.cumsum(gaps)
    arrivals = [(t + d, i) for i, t in enumerate(sent) for d in fates(rng, chain)]
    delivered = [i for _, i in sorted(arrivals)]
    assert delivered == sorted(delivered)
    if arrivals:
        first = arrivals[0][0] - sent[arrivals[0][1]]
        assert all(math.isclose(t - sent[i], first, abs_tol=1e-9) for t, i in arrivals)


def test_with_jitter_datagrams_overtake_each_other() -> None:
    rng = np.random.default_rng(7)
    chain = [Channel(delay=Delay(0.1, 0.05))]
    sent = np.arange(200) * 0.01  # 100 Hz, as setpoints and telemetry go
    arrivals = sorted((t + d, i) for i, t in enumerate(sent) for d in fates(rng, chain))
    delivered = [i for _, i in arrivals]
    assert delivered != sorted(delivered)
    assert sorted(delivered) == list(range(200))  # reordered, nothing lost


@given(delays(), seeds)
def test_a_delay_is_never_negative_and_a_uniform_one_stays_in_its_range(
    delay: Delay, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(20):
        d = delay.draw(rng)
        assert d >= 0.0
        if delay.distribution == "uniform":
            assert delay.mean - delay.jitter <= d <= delay.mean + delay.jitter


@pytest.mark.parametrize("p", [0.05, 0.2, 0.4])
def test_loss_and_duplication_happen_at_their_rates(p: float) -> None:
    rng = np.random.default_rng(0)
    n = 20_000
    lost = sum(fates(rng, [Channel(loss=p)]) == () for _ in range(n))
    doubled = sum(len(fates(rng, [Channel(duplicate=p)])) == 2 for _ in range(n))
    sd = math.sqrt(n * p * (1 - p))
    assert abs(lost - n * p) < 5 * sd
    assert abs(doubled - n * p) < 5 * sd


def test_fates_are_fixed_by_the_seed_the_vehicle_and_the_direction() -> None:
    chain = [Channel(0.3, Delay(0.1, 0.05), 0.2)]

    def run(vehicle: int, direction: str) -> list[tuple[float, ...]]:
        rng = link_rng(42, vehicle, direction)  # type: ignore[arg-type]
        return [fates(rng, chain) for _ in range(50)]

    assert run(3, "to_vehicle") == run(3, "to_vehicle")
    assert run(3, "to_vehicle") != run(4, "to_vehicle")
    assert run(3, "to_vehicle") != run(3, "from_vehicle")


def mission_with(faults: list[dict[str, object]]) -> tuple[object, ...]:
    return schedule(
        mission_from_data(
            {
                "name": "faults",
                "fleet": {"count": 4, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
                "faults": faults,
            }
        )
    )


def test_a_mission_impairment_acts_on_its_links_directions_and_window_only() -> None:
    plan = mission_with(
        [
            {"kind": "packet_loss", "to_vehicle": 0.2, "start_s": 2, "end_s": 5},
            {"kind": "latency", "vehicle": 1, "mean_ms": 100, "jitter_ms": 50},
            {"kind": "duplication", "vehicle": 2, "probability": 0.1, "direction": "from_vehicle"},
        ]
    )
    delay = Delay(0.1, 0.05, "normal")
    assert channels(plan, 0, "to_vehicle", None) == ()  # not before the mission
    assert channels(plan, 0, "to_vehicle", 1.0) == ()
    assert channels(plan, 0, "to_vehicle", 2.0) == (Channel(loss=0.2),)
    assert channels(plan, 0, "from_vehicle", 2.0) == ()  # from_vehicle 0: no impairment made
    assert channels(plan, 1, "to_vehicle", 3.0) == (Channel(loss=0.2), Channel(delay=delay))
    assert channels(plan, 1, "from_vehicle", 3.0) == (Channel(delay=delay),)
    assert channels(plan, 1, "to_vehicle", 5.0) == (Channel(delay=delay),)
    assert channels(plan, 2, "from_vehicle", 9.0) == (Channel(duplicate=0.1),)
    assert channels(plan, 2, "to_vehicle", 9.0) == ()
    assert silent(plan, 3.0) == dead(plan, 3.0) == frozenset()


def test_a_process_dies_in_its_window_and_only_a_null_end_kills_it_for_good() -> None:
    plan = mission_with(
        [
            {"kind": "process_death", "vehicle": 1, "start_s": 3, "end_s": 8},
            {"kind": "process_death", "vehicle": 3, "start_s": 4},
        ]
    )
    assert plan == (Death(1, 3.0, 8.0), Death(3, 4.0, math.inf))
    assert dead(plan, None) == dead(plan, 2.9) == frozenset()
    assert dead(plan, 3.0) == {1}
    assert dead(plan, 5.0) == {1, 3}
    assert dead(plan, 8.0) == dead(plan, 1e9) == {3}
    assert silent(plan, 5.0) == frozenset()  # a dead process is not a silent link
    assert all(channels(plan, i, "to_vehicle", 5.0) == () for i in range(4))


@given(unit, st.one_of(st.none(), ms), unit, st.integers(0, 50), st.floats(0, 1e4))
def test_the_command_line_impairs_every_link_both_ways_from_the_start(
    loss: float, latency_s: float | None, duplicate: float, vehicle: int, t: float
) -> None:
    plan = link_faults(loss, None if latency_s is None else latency_s * 1e3, None, duplicate)
    assert all(isinstance(w, Impairment) and w.start == BOOT for w in plan)
    for when in (None, t):  # before the mission and during it
        for direction in ("to_vehicle", "from_vehicle"):
            chain = channels(plan, vehicle, direction, when)  # type: ignore[arg-type]
            assert math.isclose(1 - math.prod(1 - c.loss for c in chain), loss, abs_tol=1e-9)
            assert math.isclose(
                1 - math.prod(1 - c.duplicate for c in chain), duplicate, abs_tol=1e-9
            )
            mean = sum(c.delay.mean for c in chain)
            assert math.isclose(mean, latency_s or 0.0, abs_tol=1e-12)


def test_the_host_impairs_each_socket_by_the_schedule_at_mission_time() -> None:
    """The injector's wiring, without sockets: a mission impairment acts only inside its window
    of mission time, the command line's from the start; each link draws from its own
    generator, fixed by the mission seed and the vehicle."""
    mission = mission_from_data(
        {
            "name": "faults",
            "seed": 5,
            "fleet": {"count": 3, "layout": {"kind": "grid", "center": [0, 0], "spacing": 4}},
            "faults": [
                {"kind": "packet_loss", "vehicle": 1, "from_vehicle": 0.3, "start_s": 2, "end_s": 5}
            ],
        }
    )
    host = FleetHost(mission, ("127.0.0.1", 9), link_faults=link_faults(0.0, 40.0, None, 0.0))
    host.endpoints = [UdpEndpoint(("127.0.0.1", 0)) for _ in range(3)]
    latency = Channel(delay=Delay(0.04))
    host.injector.apply(10.0)  # before the mission: only the command line's
    assert [(e.chain_in, e.chain_out) for e in host.endpoints] == [((latency,), (latency,))] * 3
    host.mission_start = 10.0
    host.injector.apply(13.0)
    assert host.endpoints[1].chain_out == (Channel(loss=0.3), latency)
    assert host.endpoints[1].chain_in == host.endpoints[0].chain_out == (latency,)
    host.injector.apply(15.0)
    assert host.endpoints[1].chain_out == (latency,)
    draws = [e.rng_out.random() for e in host.endpoints]
    assert draws == [link_rng(5, i, "from_vehicle").random() for i in range(3)]
    assert len(set(draws)) == 3
