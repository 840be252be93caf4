"""Probabilistic roadmap (seed 004 section VII.b), lazy (Bohlin & Kavraki 2000).

Build: `samples` collision-free states drawn uniformly, plus the start and the goals, each joined
to its k nearest neighbours (scipy cKDTree; the seed joins every pair that sees each other, k
nearest is the usual bound on that). Query: Dijkstra (scipy.sparse.csgraph) from the start to
the nearest goal over the edges not known to collide; the edges of that path not checked yet are
checked (one batch); colliding ones leave the roadmap and the query runs again, until a path's
edges are all free. With lazy=False every edge is checked before the first query. If the goals
are not connected, `samples` more states join the roadmap (until the node budget).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from host.arm.planning.errors import Budget, NodeBudgetExhausted, PlanningInputError
from host.arm.planning.search import Search


def _free_samples(space, rng, count: int, budget: Budget, nodes: int, it: int):
    """count free states (drawn in batches of count); returns them and the draws made."""
    got, draws = [], 0
    while sum(len(g) for g in got) < count:
        budget.check(nodes, it + draws)
        batch = space.sample(rng, count)
        draws += count
        got.append(batch[space.free(batch)])
    return np.vstack(got)[:count], draws


def prm(space, start, goals, budget: Budget, rng: np.random.Generator, *, samples: int = 400,
        k: int = 10, lazy: bool = True) -> Search:
    if int(samples) != samples or samples < 1 or int(k) != k or k < 1:
        raise PlanningInputError(f"prm: samples and k must be positive integers "
                                 f"(got samples={samples}, k={k})")
    n_goals = len(goals)
    nodes = np.vstack([start[None], goals])
    status: dict[tuple[int, int], bool] = {}  # edge -> collision-free, once checked
    it = 0
    while True:
        budget.check(len(nodes), it)
        if len(nodes) + int(samples) > budget.nodes:  # the next batch would not fit
            why = f"its next {int(samples)} samples would not fit"
            raise NodeBudgetExhausted("prm", budget.nodes, len(nodes),
                                      "; ".join(filter(None, (why, budget.detail))))
        extra, draws = _free_samples(space, rng, int(samples), budget, len(nodes), it)
        it += draws
        nodes = np.vstack([nodes, extra])
        kk = min(int(k) + 1, len(nodes))
        dist, idx = cKDTree(nodes).query(nodes, kk)
        i = np.repeat(np.arange(len(nodes)), kk - 1)
        j = idx[:, 1:].ravel()
        w = dist[:, 1:].ravel()
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        pairs, first = np.unique(np.stack([lo, hi], 1), axis=0, return_index=True)
        weights = w[first]
        keys = list(map(tuple, pairs.tolist()))
        if not lazy:
            todo = [n for n, key in enumerate(keys) if key not in status]
            if todo:
                ok = space.motion_free(nodes[pairs[todo, 0]], nodes[pairs[todo, 1]])
                status.update(zip((keys[n] for n in todo), ok.tolist(), strict=True))
        index = {key: n for n, key in enumerate(keys)}
        blocked = np.array([status.get(key) is False for key in keys], dtype=bool)
        while True:
            alive = ~blocked
            graph = coo_matrix((np.maximum(weights[alive], 1e-12),
                                (pairs[alive, 0], pairs[alive, 1])),
                               shape=(len(nodes),) * 2).tocsr()
            d, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
            g = 1 + int(np.argmin(d[1: 1 + n_goals]))
            if not np.isfinite(d[g]):
                break  # not connected: more samples
            chain = [g]
            while chain[-1] != 0:
                chain.append(int(pred[chain[-1]]))
            chain.reverse()
            edges = [(min(a, b), max(a, b)) for a, b in zip(chain[:-1], chain[1:], strict=True)]
            todo = [e for e in edges if e not in status]
            if todo:
                e = np.array(todo)
                ok = space.motion_free(nodes[e[:, 0]], nodes[e[:, 1]])
                status.update(zip(todo, ok.tolist(), strict=True))
                blocked[[index[t] for t, free in zip(todo, ok, strict=True) if not free]] = True
            if all(status[e] for e in edges):
                roadmap = np.stack([nodes[pairs[alive, 0]], nodes[pairs[alive, 1]]], axis=1)
                return Search(nodes[chain], len(nodes), it, roadmap)
