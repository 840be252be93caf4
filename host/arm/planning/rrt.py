"""Rapidly-exploring random trees (seed 004 section VII.a): RRT with goal bias, RRT-Connect and
RRT*, in any Space (a 2-D map, or the arm's joint space).

RRT (LaValle 1998): grow a tree from the start; each iteration picks a random state (the goal
with probability goal_bias), finds the nearest tree node and adds the point `step` towards it
when that motion is free. The run ends when a new node is within `step` of a goal and sees it.
RRT-Connect (Kuffner & LaValle 2000): a tree at each end; one extends a step towards a random
state, the other then grows straight at the new node, `step` by `step`, as far as it is free;
they swap roles; the run ends when the trees meet.
RRT* (Karaman & Frazzoli 2011): RRT whose new node takes the cheapest parent among the nodes
within r(n) = min(step, gamma (log n / n)^(1/d)), gamma = 2 (1 + 1/d)^(1/d) (mu / zeta_d)^(1/d)
(mu: the box's volume, zeta_d: the unit ball's), and rewires those neighbours through it when
that is cheaper; parents are tried cheapest first (the first free edge wins) and a neighbour's
edge is checked only if rewiring it would pay, so most edges are never checked. It draws
`iterations` samples (more until it has a path, within the budgets) and returns the cheapest
path to a goal; a budget that runs out once a path is known ends the refinement early instead of
raising.
Nearest neighbours: neighbors.GrowingNearest (a cKDTree rebuilt each time the tree has grown by
half, the newest points scanned in numpy; RRT and RRT* query each chunk of samples at once).
"""

from __future__ import annotations

import math

import numpy as np

from host.arm.planning.errors import Budget, BudgetExhausted
from host.arm.planning.neighbors import GrowingNearest
from host.arm.planning.search import SampleStream, Search, steer, trace


def _edges(points: np.ndarray, parent) -> np.ndarray:
    child = np.flatnonzero(np.asarray(parent) >= 0)
    return np.stack([points[np.asarray(parent)[child]], points[child]], axis=1)


def _nearest_goal(goals: np.ndarray, x: np.ndarray) -> tuple[int, float]:
    diff = goals - x
    d2 = np.einsum("ij,ij->i", diff, diff)
    g = int(np.argmin(d2))
    return g, math.sqrt(float(d2[g]))


def _hinted(samples: SampleStream, tree: GrowingNearest):
    """(sample, hint) without end: each chunk of samples queried against the tree at once (the
    batch half of the rebuild/batch strategy; a hint is dropped once the tree is rebuilt)."""
    while True:
        chunk = samples.chunk()
        idx, dist, version = tree.query_tree(chunk)
        for x, i, d in zip(chunk, idx, dist, strict=True):
            yield x, (int(i), float(d), version)


def _extend(space, tree: GrowingNearest, x: np.ndarray, step: float, hint=None):
    """The tree's step towards x: (nearest node, new point) when that motion is free, else
    None."""
    i, dist = tree.nearest(x, hint)
    if dist == 0.0:
        return None
    new = steer(tree.points[i], x, step)
    return (i, new) if space.segment_free(tree.points[i], new) else None


def rrt(space, start, goals, budget: Budget, rng: np.random.Generator, *, step: float,
        goal_bias: float = 0.1) -> Search:
    tree = GrowingNearest(1024, space.dim)
    tree.add(start)
    parent = [-1]
    samples = SampleStream(space, rng, goals, goal_bias)
    it = 0
    for x, hint in _hinted(samples, tree):
        budget.check(tree.n, it)
        it += 1
        step_to = _extend(space, tree, x, step, hint)
        if step_to is None:
            continue
        i, new = step_to
        j = tree.add(new)
        parent.append(i)
        g, gap = _nearest_goal(goals, new)
        if gap <= step and space.segment_free(new, goals[g]):
            tree.add(goals[g])
            parent.append(j)
            pts = tree.points[: tree.n]
            return Search(trace(pts, parent, tree.n - 1), tree.n, it, _edges(pts, parent))


def _grow_towards(space, tree: GrowingNearest, parent: list, i: int, target: np.ndarray,
                  step: float) -> tuple[int, bool]:
    """Add points `step` apart from node i towards target as far as the motion is free (the
    pieces checked in one batch); returns the last node added (or i) and whether it is target."""
    a = tree.points[i].copy()
    pieces = max(1, math.ceil(float(np.linalg.norm(target - a)) / step))
    way = a + (target - a) * (np.arange(pieces + 1) / pieces)[:, None]
    way[-1] = target
    free = space.motion_free(way[:-1], way[1:])
    reach = pieces if free.all() else int(np.argmin(free))
    last = i
    for k in range(1, reach + 1):
        last_new = tree.add(way[k])
        parent.append(last)
        last = last_new
    return last, reach == pieces


def rrt_connect(space, start, goals, budget: Budget, rng: np.random.Generator, *,
                step: float) -> Search:
    trees = [GrowingNearest(1024, space.dim), GrowingNearest(1024, space.dim)]
    parents: list[list[int]] = [[-1], [-1] * len(goals)]
    trees[0].add(start)
    for g in goals:
        trees[1].add(g)
    samples = SampleStream(space, rng, goals, 0.0)
    a = 0  # the tree that extends this iteration
    it = 0
    while True:
        budget.check(trees[0].n + trees[1].n, it)
        it += 1
        ta, tb = trees[a], trees[1 - a]
        step_to = _extend(space, ta, next(samples), step)
        if step_to is not None:
            i, new = step_to
            j = ta.add(new)
            parents[a].append(i)
            k, _ = tb.nearest(new)
            last, met = _grow_towards(space, tb, parents[1 - a], k, new, step)
            if met:
                half_a = trace(ta.points[: ta.n], parents[a], j)
                half_b = trace(tb.points[: tb.n], parents[1 - a], last)[::-1][1:]
                path = np.vstack([half_a, half_b] if a == 0 else [half_b[::-1], half_a[::-1]])
                edges = np.vstack([_edges(t.points[: t.n], p)
                                   for t, p in zip(trees, parents, strict=True)])
                return Search(path, trees[0].n + trees[1].n, it, edges)
        a = 1 - a


def rrt_star(space, start, goals, budget: Budget, rng: np.random.Generator, *, step: float,
             goal_bias: float = 0.05, iterations: int = 300) -> Search:
    d = space.dim
    volume = float(np.prod(space.upper - space.lower))
    unit_ball = math.pi ** (d / 2) / math.gamma(d / 2 + 1)
    gamma = 2.0 * (1.0 + 1.0 / d) ** (1.0 / d) * (volume / unit_ball) ** (1.0 / d)
    tree = GrowingNearest(1024, d)
    tree.add(start)
    parent, cost, children = [-1], [0.0], [[]]
    at_goal: dict[int, tuple[int, float]] = {}  # node -> (goal index, distance to it)
    samples = SampleStream(space, rng, goals, goal_bias)
    it = 0
    for x, hint in _hinted(samples, tree):
        if it >= iterations and at_goal:
            break
        try:
            budget.check(tree.n, it)
        except BudgetExhausted:
            if at_goal:
                break  # a budget cuts the refinement short: the best path so far
            raise
        it += 1
        step_to = _extend(space, tree, x, step, hint)
        if step_to is None:
            continue
        i, new = step_to
        radius = min(step, gamma * (math.log(tree.n + 1) / (tree.n + 1)) ** (1.0 / d))
        near = tree.within(new, radius)
        near = near[near != i].tolist()
        pts = tree.points
        cand = [i] + near
        diff = pts[cand] - new
        link = np.sqrt(np.einsum("ij,ij->i", diff, diff)).tolist()
        seen = {i: True}  # edges to the new node checked so far
        # the cheapest parent: candidates by cost, the first whose edge is free (i's is)
        total = [cost[k] + lk for k, lk in zip(cand, link, strict=True)]
        best = 0
        for n in sorted(range(len(cand)), key=total.__getitem__):
            if total[n] >= total[0] or n == 0:
                break
            seen[cand[n]] = space.segment_free(pts[cand[n]], new)
            if seen[cand[n]]:
                best = n
                break
        j = tree.add(new)
        parent.append(cand[best])
        cost.append(total[best])
        children.append([])
        children[cand[best]].append(j)
        for k, lk in zip(cand, link, strict=True):  # rewire through the new node
            if cost[j] + lk < cost[k] - 1e-12 and k != parent[j]:
                if k not in seen:
                    seen[k] = space.segment_free(pts[k], new)
                if not seen[k]:
                    continue
                children[parent[k]].remove(k)
                parent[k] = j
                children[j].append(k)
                shift, stack = cost[j] + lk - cost[k], [k]
                while stack:
                    m = stack.pop()
                    cost[m] += shift
                    stack.extend(children[m])
        g, gap = _nearest_goal(goals, new)
        if gap <= step and space.segment_free(new, goals[g]):
            at_goal[j] = (g, gap)
    end = min(at_goal, key=lambda n: cost[n] + at_goal[n][1])
    pts = tree.points[: tree.n]
    path = np.vstack([trace(pts, parent, end), goals[at_goal[end][0]][None]])
    return Search(path, tree.n, it, _edges(pts, parent))
