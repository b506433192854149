"""The one radius graph per tick: agrees with a brute-force O(n^2) search."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmd.core.neighbours import radius_graph


def _brute_pairs(pos: np.ndarray, radius: float) -> set[tuple[int, int]]:
    n = pos.shape[0]
    out = set()
    for a in range(n):
        for b in range(a + 1, n):
            if np.hypot(*(pos[b] - pos[a])) <= radius:
                out.add((a, b))
    return out


configs = st.tuples(
    st.integers(0, 40), st.integers(0, 2**32 - 1), st.floats(0.1, 20.0, allow_nan=False)
)


@settings(max_examples=80, deadline=None)
@given(configs)
def test_radius_graph_equals_brute_force(cfg: tuple[int, int, float]) -> None:
    n, seed, radius = cfg
    pos = np.random.default_rng(seed).uniform(-20.0, 20.0, (n, 2))
    g = radius_graph(pos, radius)
    pairs = list(zip(g.i.tolist(), g.j.tolist(), strict=True))
    assert len(pairs) == len(set(pairs))  # no duplicate edges
    assert all(a < b for a, b in pairs)
    assert set(pairs) == _brute_pairs(pos, radius)
    np.testing.assert_allclose(g.offset, pos[g.j] - pos[g.i])
    np.testing.assert_allclose(g.dist, np.hypot(g.offset[:, 0], g.offset[:, 1]))
    assert np.all(g.dist <= radius)
    # Degree agrees with a brute-force count.
    brute_deg = [
        sum(1 for b in range(n) if b != a and np.hypot(*(pos[b] - pos[a])) <= radius)
        for a in range(n)
    ]
    np.testing.assert_array_equal(g.degree(), brute_deg)


@settings(max_examples=80, deadline=None)
@given(configs)
def test_nearest_distance_equals_brute_force(cfg: tuple[int, int, float]) -> None:
    n, seed, radius = cfg
    pos = np.random.default_rng(seed).uniform(-20.0, 20.0, (n, 2))
    got = radius_graph(pos, radius).nearest_distance()
    for a in range(n):
        d = [np.hypot(*(pos[b] - pos[a])) for b in range(n) if b != a]
        within = [x for x in d if x <= radius]
        if within:
            np.testing.assert_allclose(got[a], min(within))
        else:
            assert np.isinf(got[a])


def test_radius_is_inclusive_and_isolated_nodes_are_inf() -> None:
    pos = np.array([[0.0, 0.0], [3.0, 4.0], [100.0, 0.0]])
    g = radius_graph(pos, 5.0)
    assert list(zip(g.i.tolist(), g.j.tolist(), strict=True)) == [(0, 1)]
    np.testing.assert_allclose(g.nearest_distance(), [5.0, 5.0, np.inf])


def test_tiny_graphs() -> None:
    for n in (0, 1):
        g = radius_graph(np.zeros((n, 2)), 1.0)
        assert g.n == n
        assert g.i.size == 0
        assert np.all(np.isinf(g.nearest_distance()))


def test_degree_with_mask_and_restrict() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    g = radius_graph(pos, 3.0)
    short = g.dist <= 1.5
    np.testing.assert_array_equal(g.degree(short), [1, 1, 0])
    sub = g.restrict(short)
    np.testing.assert_array_equal(sub.degree(), [1, 1, 0])
    np.testing.assert_allclose(sub.nearest_distance(), [1.0, 1.0, np.inf])
