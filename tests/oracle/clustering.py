"""Sub-networks after an attack: DBSCAN on the active UAVs' positions (Section IV).

DBSCAN's eps is the communication range, so the tick's shared radius graph is exactly its
eps-neighbourhood (Definition 1) and no second neighbour search is needed. With min_samples = 1
every point is a core point and the density-based clusters (Definitions 3-6) are the connected
components of that graph; that case, the default, is computed here by min-label propagation
with pointer jumping (about a hundred times faster than a scikit-learn call per tick, and tested
equal to it). Other min_samples go to scikit-learn's DBSCAN on the same graph, given as a
precomputed sparse metric.
Noise points become clusters of one UAV ("a cluster can be composed of only one UAV", Section II).

Labels are canonical: clusters numbered 0, 1, ... in order of their lowest-indexed member, so
they do not depend on the search order and a partition has one labelling.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from sklearn.cluster import DBSCAN

from tests.oracle.geometry import IntArray
from tests.oracle.neighbours import NeighbourGraph


def canonical_labels(labels: IntArray) -> IntArray:
    """Renumber clusters 0.. in order of each cluster's lowest member index."""
    if labels.size == 0:
        return labels.astype(np.int64)
    uniq, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(uniq.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(uniq.size)
    return rank[inverse.reshape(-1)]


def component_labels(graph: NeighbourGraph) -> IntArray:
    """Canonical connected-component labels of the graph.

    Every node starts labelled with its own index; each round, both ends of every edge take the
    smaller label, then labels jump to their label's label. At the fixed point both ends of
    every edge agree, so each component carries one label, which is its lowest node index
    (labels only decrease and never leave the component). Numbering the distinct labels in
    increasing order is then the canonical numbering.
    """
    labels = np.arange(graph.n)
    i, j = graph.i, graph.j
    while True:
        low = np.minimum(np.take(labels, i), np.take(labels, j))
        new = labels.copy()
        np.minimum.at(new, i, low)
        np.minimum.at(new, j, low)
        jumped = np.take(new, new)
        while not np.array_equal(jumped, new):  # jump until every label is a root
            new, jumped = jumped, np.take(jumped, jumped)
        if np.array_equal(new, labels):
            break
        labels = new
    return np.unique(labels, return_inverse=True)[1].astype(np.int64)


def _sparse(graph: NeighbourGraph, data: np.ndarray) -> csr_matrix:
    rows = np.concatenate((graph.i, graph.j))
    cols = np.concatenate((graph.j, graph.i))
    return csr_matrix((np.concatenate((data, data)), (rows, cols)), shape=(graph.n, graph.n))


def dbscan_labels(graph: NeighbourGraph, min_samples: int = 1) -> IntArray:
    """Canonical cluster label per node (Section IV), noise points as singleton clusters."""
    n = graph.n
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if min_samples <= 1:
        return component_labels(graph)
    # A zero distance would read as "no edge" in a sparse metric: keep coincident UAVs linked.
    dist = np.maximum(graph.dist, 1e-12)
    raw = DBSCAN(eps=graph.radius, min_samples=min_samples, metric="precomputed").fit(
        _sparse(graph, dist)
    )
    labels = np.asarray(raw.labels_, dtype=np.int64)
    noise = labels < 0
    labels[noise] = labels.max(initial=-1) + 1 + np.arange(int(noise.sum()))
    return canonical_labels(labels)
