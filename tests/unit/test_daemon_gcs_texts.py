"""What swarmd says to a ground station in text: STATUSTEXT chunked as MAVLink 2 chunks it, so
that no text is cut at 50 characters (issue 12: `daemon/gcs.py` cut them), and the network's
splits and merges damped."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarmd import mavlink as mav
from swarmd.daemon.gcs import INFO, GcsReporter, Texts


def on_the_wire(msgs: list[mav.Message]) -> list[tuple[int, int, str]]:
    """Each message encoded and parsed back: (id, chunk_seq, text)."""
    out = []
    sender, receiver = mav.Codec(1, 191), mav.Codec(255, 190)
    for msg in msgs:
        (back,) = receiver.parse(sender.encode(msg)).messages
        out.append((int(back.id), int(back.chunk_seq), mav.text(back, "text")))
    return out


def test_a_short_text_is_one_message_with_id_0() -> None:
    assert on_the_wire(Texts()(INFO, "sysid 3 left the network")) == [
        (0, 0, "sysid 3 left the network")
    ]


@given(
    st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), min_size=51, max_size=400)
)
def test_a_long_text_arrives_whole_in_chunks_sharing_an_id(text: str) -> None:
    got = on_the_wire(Texts()(INFO, text))
    assert {i for i, _, _ in got} == {1}
    assert [seq for _, seq, _ in got] == list(range(len(got)))
    assert "".join(t for _, _, t in got) == text
    assert len(got[-1][2]) < 50  # the last chunk ends the text, as QGroundControl expects


def test_a_text_filling_its_last_chunk_is_ended_by_an_empty_one() -> None:
    got = on_the_wire(Texts()(INFO, "x" * 100))
    assert [(seq, len(t)) for _, seq, t in got] == [(0, 50), (1, 50), (2, 0)]


def test_each_long_text_takes_the_next_id_and_they_wrap_past_65535() -> None:
    texts = Texts()
    first, second = texts(INFO, "a" * 60), texts(INFO, "b" * 60)
    assert (first[0].id, second[0].id) == (1, 2)
    texts.last_id = 0xFFFF
    assert texts(INFO, "c" * 60)[0].id == 1  # 0 means "not chunked": never used for chunks


def test_a_flickering_network_is_told_at_most_once_a_second_with_its_newest_count() -> None:
    """Issue 12: split/merge texts came 7 times a second from a network at the edge of its
    communication range."""
    reporter = GcsReporter([(0, 1), (0, 2)], None)
    mode, cluster = np.zeros(2, dtype=np.int64), np.zeros(2, dtype=np.int64)
    said: list[tuple[float, str]] = []
    for k in range(50):  # 5 s at 10 Hz, the count flipping between 1 and 2 every tick
        t = k * 0.1
        _, swarm = reporter.tick(t, 0, mode, cluster, 1 + k % 2)
        said += [(t, mav.text(m, "text")) for m in swarm]
    assert 3 <= len(said) <= 5
    gaps = np.diff([t for t, _ in said])
    assert (gaps >= 1.0 - 1e-9).all()
