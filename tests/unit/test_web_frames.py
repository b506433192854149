"""The console's binary frame (CONSOLE.md): every field back as sent, at the offsets the page
reads, for any swarm."""

from __future__ import annotations

import struct

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from swarmd.daemon.outlet import SwarmFrame
from swarmd.web.frames import HEADER, decode, encode


@st.composite
def frames(draw: st.DrawFn) -> SwarmFrame:
    n = draw(st.integers(0, 300))
    m = draw(st.integers(0, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    return SwarmFrame(
        t=draw(st.floats(0, 1e6)),
        pose=rng.uniform(-1e4, 1e4, (n, 3)),
        age=rng.uniform(0, 30, n),
        mode=rng.integers(0, 5, n),
        cluster=rng.integers(-1, 40, n),
        active=rng.random(n) < 0.8,
        terminated=rng.random(n) < 0.1,
        pred_pose=rng.uniform(-1e3, 1e3, (m, 3)),
        pred_seen=rng.random(m) < 0.5,
        target=rng.uniform(-100, 100, 2),
    )


@given(frames())
def test_a_frame_reads_back_as_sent(f: SwarmFrame) -> None:
    data = encode(f)
    g = decode(data)
    assert g.t == f.t
    np.testing.assert_allclose(g.pose, f.pose, rtol=1e-6, atol=1e-3)  # float32
    np.testing.assert_allclose(g.age, f.age, rtol=1e-6)
    np.testing.assert_array_equal(g.mode, f.mode)
    np.testing.assert_array_equal(g.cluster, f.cluster)
    np.testing.assert_array_equal(g.active, f.active)
    np.testing.assert_array_equal(g.terminated, f.terminated)
    np.testing.assert_allclose(g.pred_pose, f.pred_pose, rtol=1e-6, atol=1e-3)
    np.testing.assert_array_equal(g.pred_seen, f.pred_seen)
    n, m = f.mode.size, f.pred_seen.size
    pad = -2 * n % 4
    assert len(data) == HEADER.size + 16 * n + 2 * n + pad + 2 * n + pad + 13 * m


def test_the_layout_is_the_one_the_page_reads() -> None:
    n = 3
    f = SwarmFrame(
        2.5, np.array([[1.0, 2.0, 0.5], [3.0, 4.0, -0.5], [5.0, 6.0, 1.0]]), np.zeros(n),
        np.array([0, 1, 4]), np.array([0, -1, 7]), np.array([True, False, True]),
        np.array([False, False, True]), np.array([[9.0, 8.0, 0.0]]), np.array([True]),
        np.array([60.0, 61.0]),
    )  # fmt: skip
    data = encode(f)
    assert data[0] == 1
    assert struct.unpack_from("<HI", data, 2) == (1, 3)
    assert struct.unpack_from("<d2f", data, 8) == (2.5, 60.0, 61.0)
    assert struct.unpack_from("<3f", data, 24) == (1.0, 3.0, 5.0)  # x of every vehicle first
    cluster_at = 24 + 16 * n
    assert struct.unpack_from("<3h", data, cluster_at) == (0, -1, 7)
    mode_at = cluster_at + 2 * n + 2  # aligned to 4
    assert tuple(data[mode_at : mode_at + 3]) == (0, 1, 4)
    assert tuple(data[mode_at + 3 : mode_at + 6]) == (1, 0, 3)  # in network 1, terminated 2
    pred_at = mode_at + 2 * n + 2
    assert pred_at % 4 == 0
    assert struct.unpack_from("<f", data, pred_at) == (9.0,)
