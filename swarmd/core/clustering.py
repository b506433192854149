"""Sub-networks after an attack: DBSCAN on the active UAVs' positions (Section IV).

DBSCAN's eps is the communication range, so the tick's shared radius graph is exactly its
eps-neighbourhood (Definition 1) and no second neighbour search is needed. With min_samples = 1
every point is a core point and the density-based clusters (Definitions 3-6) are the connected
components of that graph; that case, the default, is computed here by union-find (tested equal
to scikit-learn's DBSCAN). Other min_samples go to scikit-learn's DBSCAN on the same graph,
given as a precomputed sparse metric. Noise points become clusters of one UAV ("a cluster can be
composed of only one UAV", Section II).

Labels are canonical: clusters numbered 0, 1, ... in order of their lowest-indexed member, so
they do not depend on the search order and a partition has one labelling.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from sklearn.cluster import DBSCAN

from swarmd.core.geometry import IntArray
from swarmd.core.jit import njit
from swarmd.core.neighbours import NeighbourGraph


@njit
def _find(parent: IntArray, k: int) -> int:
    root = k
    while parent[root] != root:
        root = parent[root]
    while parent[k] != root:  # path compression
        parent[k], k = root, parent[k]
    return root


@njit
def components(graph: NeighbourGraph) -> tuple[IntArray, int]:
    """Canonical connected-component labels (clusters numbered by their lowest member) and
    their count. Unions keep the lower index as the root, so a root is its component's lowest
    member and labels can be handed out in one pass in index order."""
    n = graph.n
    parent = np.arange(n)
    for e in range(graph.i.shape[0]):
        a = _find(parent, graph.i[e])
        b = _find(parent, graph.j[e])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    labels = np.empty(n, np.int64)
    count = 0
    for k in range(n):
        root = _find(parent, k)
        if root == k:
            labels[k] = count
            count += 1
        else:
            labels[k] = labels[root]
    return labels, count


def component_labels(graph: NeighbourGraph) -> IntArray:
    """Canonical connected-component labels of the graph."""
    labels, _ = components(graph)
    return labels


def canonical_labels(labels: IntArray) -> IntArray:
    """Renumber clusters 0.. in order of each cluster's lowest member index."""
    if labels.size == 0:
        return labels.astype(np.int64)
    uniq, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(uniq.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(uniq.size)
    return rank[inverse.reshape(-1)]


def dbscan_labels(graph: NeighbourGraph, min_samples: int = 1) -> IntArray:
    """Canonical cluster label per node (Section IV), noise points as singleton clusters."""
    n = graph.n
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if min_samples <= 1:
        return component_labels(graph)
    # A zero distance would read as "no edge" in a sparse metric: keep coincident UAVs linked.
    dist = np.maximum(graph.dist, 1e-12)
    rows = np.concatenate((graph.i, graph.j))
    cols = np.concatenate((graph.j, graph.i))
    metric = csr_matrix((np.concatenate((dist, dist)), (rows, cols)), shape=(n, n))
    raw = DBSCAN(eps=graph.radius, min_samples=min_samples, metric="precomputed").fit(metric)
    labels = np.asarray(raw.labels_, dtype=np.int64)
    noise = labels < 0
    labels[noise] = labels.max(initial=-1) + 1 + np.arange(int(noise.sum()))
    return canonical_labels(labels)
