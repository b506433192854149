"""Sub-networks after an attack: DBSCAN on the active UAVs' positions (Section IV).

DBSCAN's eps is the communication range, so the tick's shared radius graph is exactly its
eps-neighbourhood (Definition 1) and no second neighbour search is needed. With min_samples = 1
every point is a core point and the density-based clusters (Definitions 3-6) are the connected
components of that graph; that case, the default, is computed by scipy's connected components,
about a hundred times faster than a scikit-learn call per tick and tested equal to it. Other
min_samples go to scikit-learn's DBSCAN on the same graph, given as a precomputed sparse metric.
Noise points become clusters of one UAV ("a cluster can be composed of only one UAV", Section II).

Labels are canonical: clusters numbered 0, 1, ... in order of their lowest-indexed member, so
they do not depend on the search order and a partition has one labelling.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from sklearn.cluster import DBSCAN

from swarmd.core.geometry import IntArray
from swarmd.core.neighbours import NeighbourGraph


def canonical_labels(labels: IntArray) -> IntArray:
    """Renumber clusters 0.. in order of each cluster's lowest member index."""
    if labels.size == 0:
        return labels.astype(np.int64)
    uniq, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(uniq.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(uniq.size)
    return rank[inverse.reshape(-1)]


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
        _, labels = connected_components(
            _sparse(graph, np.ones(graph.i.size)), directed=False, return_labels=True
        )
        return canonical_labels(labels.astype(np.int64))
    # A zero distance would read as "no edge" in a sparse metric: keep coincident UAVs linked.
    dist = np.maximum(graph.dist, 1e-12)
    raw = DBSCAN(eps=graph.radius, min_samples=min_samples, metric="precomputed").fit(
        _sparse(graph, dist)
    )
    labels = np.asarray(raw.labels_, dtype=np.int64)
    noise = labels < 0
    labels[noise] = labels.max(initial=-1) + 1 + np.arange(int(noise.sum()))
    return canonical_labels(labels)
