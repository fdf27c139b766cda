"""Contact rule of the alpha-shape: a new contact must pass a stricter alpha.

The plain alpha test decides every step afresh which elements are fluid, so an
element that bridges a gap — a drop meeting the body, a cavity closing, a jet
touching a wall — joins the fluid as soon as its circumradius is below
``alpha h``, and the gap's area is counted as water. Leyssens, Lambrechts &
Remacle (arXiv:2403.18416) keep the previous step's advected domain as the
fluid and test only where it changes. This is the combinatorial form of that
idea: a node pair is *known* when the two nodes were at most two kept edges
apart at the previous step (an edge flip inside the fluid joins nodes that
shared a neighbour); an element with an unknown pair is a new contact and is
kept only if ``R < alpha_contact h``. Inserted nodes, which the previous step
did not have, make no contact.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy import sparse

__all__ = ["kept_edges", "ContactRule"]


def _simplex_edges(simplices):
    """All node pairs of each simplex: ``(S * d(d+1)/2, 2)``, simplex by simplex."""
    d1 = simplices.shape[1]
    pairs = np.array(list(combinations(range(d1), 2)))
    return simplices[:, pairs].reshape(-1, 2)


def kept_edges(tess, ids):
    """Node pairs (as ``ids``) that share a kept simplex of ``tess``, each once, sorted rows."""
    e = np.sort(np.asarray(ids, np.int64)[_simplex_edges(tess.simplices[tess.kept_simplices])],
                axis=1)
    if not len(e):
        return np.zeros((0, 2), np.int64)
    m = int(e.max()) + 1
    key = np.unique(e[:, 0] * m + e[:, 1])  # 1-D unique: much faster than unique(axis=0)
    return np.column_stack([key // m, key % m])


class ContactRule:
    """``keep(tess, kept)`` of :class:`~mfem_py.Tessellation`: new contacts need ``alpha_contact``.

    Parameters
    ----------
    alpha_contact : float
        Alpha of an element with a pair of nodes unknown to each other (below
        the alpha-shape's own, so that a gap closes later than it would).
    edges : ndarray of int, shape (E, 2)
        The previous step's kept node pairs, as ids (:func:`kept_edges`).
    ids : ndarray of int, shape (N,)
        Ids of the nodes of the tessellation the rule is applied to.
    """

    def __init__(self, alpha_contact, edges, ids):
        self.alpha_contact = float(alpha_contact)
        self.ids = np.asarray(ids)
        edges = np.asarray(edges).reshape(-1, 2)
        self.known_ids = np.unique(edges)
        n = len(self.known_ids)
        i, j = np.searchsorted(self.known_ids, edges.T)
        A = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
        A = A + A.T + sparse.identity(n, format="csr")
        A2 = (A @ A).tocoo()  # within two kept edges
        self._keys = np.sort(A2.row.astype(np.int64) * n + A2.col)
        self._n = n

    def _known(self, a, b):
        """Whether node pairs ``(a, b)`` (tessellation indices) were within two kept edges;
        a node the previous step did not have counts as known."""
        ids = self.ids
        ia, ib = ids[np.minimum(a, len(ids) - 1)], ids[np.minimum(b, len(ids) - 1)]
        pa = np.searchsorted(self.known_ids, ia)
        pb = np.searchsorted(self.known_ids, ib)
        pa_c, pb_c = np.minimum(pa, self._n - 1), np.minimum(pb, self._n - 1)
        had_a = (a < len(ids)) & (self._n > 0) & (self.known_ids[pa_c] == ia)
        had_b = (b < len(ids)) & (self._n > 0) & (self.known_ids[pb_c] == ib)
        key = pa_c.astype(np.int64) * self._n + pb_c
        pos = np.minimum(np.searchsorted(self._keys, key), len(self._keys) - 1)
        linked = (len(self._keys) > 0) & (self._keys[pos] == key)
        return ~(had_a & had_b) | linked

    def contacts(self, tess, kept):
        """Mask of the kept elements that have a node pair unknown to each other."""
        s = np.flatnonzero(kept[tess.simplex_element] & ~tess.flat)
        e = _simplex_edges(tess.simplices[s])
        wall = tess.is_wall[e]
        ok = self._known(e[:, 0], e[:, 1]) | (wall[:, 0] & wall[:, 1])
        per = e.shape[0] // max(len(s), 1)
        new = ~ok.reshape(len(s), per).all(axis=1) if len(s) else np.zeros(0, bool)
        out = np.zeros(tess.n_elements, bool)
        out[tess.simplex_element[s[new]]] = True
        return out & kept

    def __call__(self, tess, kept):
        if self._n == 0 or not len(self._keys):  # no memory: the plain alpha test
            return kept
        new = self.contacts(tess, kept)
        too_big = tess.element_circumradius >= self.alpha_contact * tess.element_h
        return kept & ~(new & too_big)
