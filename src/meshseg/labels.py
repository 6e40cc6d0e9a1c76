"""Label arrays: canonical numbering and edge-connected components.

Every labelling meshseg returns is numbered ``0..k-1`` by **first
appearance**: region 0 is the region of face 0, region 1 the region of the
lowest-numbered face not in region 0, and so on. The numbering therefore
depends only on the partition and the face order, never on how it was
computed.
"""

from __future__ import annotations

import numpy as np
from ._jit import njit

from ._validate import canonical, index_pairs

__all__ = ["relabel_first_appearance", "split_connected", "region_pairs"]


def relabel_first_appearance(labels):
    """Renumber `labels` ``0..k-1`` in order of each region's lowest face.

    Parameters
    ----------
    labels : (m,) int
        Any integer ids (need not be contiguous or non-negative).

    Returns
    -------
    (m,) int64
        A new array; the input is not modified.

    Examples
    --------
    >>> relabel_first_appearance(np.array([7, 7, 3, 9, 3])).tolist()
    [0, 0, 1, 2, 1]
    """
    labels = np.asarray(labels)
    if labels.size == 0:
        return np.zeros(0, dtype=np.int64)
    if labels.dtype.kind in "iu" and labels.ndim == 1:
        lo = int(labels.min())
        hi = int(labels.max())
        # Ids in a range not much wider than the array (face indices, as
        # stage 1 returns, or labels already 0..k-1): one pass with a table.
        if lo >= 0 and hi < 4 * labels.size + 64:
            return _relabel_dense(canonical(labels, np.int64), hi + 1)
    uniq, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(uniq.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(uniq.size)
    return rank[inverse.reshape(-1)]


@njit(cache=True)
def _relabel_dense(labels, size):
    table = np.full(size, -1, dtype=np.int64)
    out = np.empty(labels.shape[0], dtype=np.int64)
    k = 0
    for i in range(labels.shape[0]):
        x = labels[i]
        r = table[x]
        if r < 0:
            r = k
            table[x] = k
            k += 1
        out[i] = r
    return out


def split_connected(labels, face_pairs):
    """Split every label into its edge-connected components, renumbered.

    Parameters
    ----------
    labels : (m,) int
    face_pairs : (p, 2) int64
        Adjacent face pairs (`meshseg.adjacency.Topology.face_pairs`).

    Returns
    -------
    (m,) int64
        Labels numbered by first appearance in which each region is one
        edge-connected component of a region of `labels`.
    """
    labels = canonical(labels, np.int64)
    pairs = index_pairs(face_pairs)
    return _split_kernel(labels, pairs)


def region_pairs(labels, face_pairs):
    """Adjacent region pairs ``(a, b)``, ``a < b``, unique and sorted.

    Parameters
    ----------
    labels : (m,) int64
    face_pairs : (p, 2) int64

    Returns
    -------
    (q, 2) int64
    """
    la = labels[face_pairs[:, 0]]
    lb = labels[face_pairs[:, 1]]
    keep = la != lb
    pr = np.stack([np.minimum(la[keep], lb[keep]), np.maximum(la[keep], lb[keep])], axis=1)
    if pr.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(pr, axis=0).astype(np.int64)


@njit(cache=True)
def _split_kernel(labels, pairs):
    """Edge-connected components of each label, numbered by first appearance.

    The numbering depends only on the partition, so union-find over the
    pairs and a scan of the faces in order give `split_connected`'s result.
    """
    m = labels.shape[0]
    parent = np.arange(m)
    for i in range(pairs.shape[0]):
        a = pairs[i, 0]
        b = pairs[i, 1]
        if labels[a] != labels[b]:
            continue
        ra = a
        while parent[ra] != ra:
            parent[ra] = parent[parent[ra]]
            ra = parent[ra]
        rb = b
        while parent[rb] != rb:
            parent[rb] = parent[parent[rb]]
            rb = parent[rb]
        if ra < rb:
            parent[rb] = ra
        elif rb < ra:
            parent[ra] = rb
    out = np.empty(m, dtype=np.int64)
    new = -np.ones(m, dtype=np.int64)
    k = 0
    for f in range(m):
        r = f
        while parent[r] != r:
            r = parent[r]
        if new[r] < 0:
            new[r] = k
            k += 1
        out[f] = new[r]
    return out
