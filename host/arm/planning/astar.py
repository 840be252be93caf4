"""A* on a grid (seed 004 section VII.c): a lattice of reduced resolution over the map, moves
given by a connection matrix.

The seed's connection matrix: a small matrix with one '2', the robot's cell, a 1 at every cell it
may move to in one step and 0 elsewhere; "more ones, more flexibility of turns, better paths, at
a greater computational cost". As drawn, the matrix's top row is +y (up) and its right column +x,
so [[0,1,0],[1,2,1],[0,1,0]] gives the 4-connected moves, a 3 x 3 of ones around the 2 the
8-connected ones, and CONNECTIONS[16] adds the eight knight moves of a 5 x 5.

Reduced resolution ("the map resolution is reduced ... the resolution is an algorithm
parameter"): the A* nodes are the centres of cells of cell_size map units (a lattice f =
cell_size / resolution map cells apart); a move between two is allowed when the segment between
them meets no occupied map cell (closed squares, grid.touched_cells: a diagonal move never cuts
between two occupied cells), checked on the full-resolution map, so the coarse lattice loses no
passage a move can thread. Every node translates the segment's footprint by whole map cells, so
each move's footprint is computed once and the moves allowed from every node are the AND of
shifted, strided copies of the map (numpy, no per-node check). A move costs its length. The start
and each goal join the nearest lattice node(s) in sight (those within cell_size / sqrt(2)).

The heuristic is the move set's free-space distance to the goal (its gauge: for a displacement d
between the angularly adjacent moves m_a, m_b, d = alpha m_a + beta m_b, h = alpha |m_a| +
beta |m_b|): admissible and consistent, so the path is optimal for the move set (octile distance
for 8 moves, Manhattan for 4). The search is a binary-heap A* in Python (heapq), ties broken
towards deeper nodes.
"""

from __future__ import annotations

import heapq
import math
from pathlib import Path

import numpy as np

from host.arm.planning.errors import Budget, InvalidEndpoint, NoPath, PlanningInputError
from host.arm.planning.grid import OccupancyMap, touched_cells
from host.arm.planning.search import Search

CONNECTIONS = {
    4: [[0, 1, 0], [1, 2, 1], [0, 1, 0]],
    8: [[1, 1, 1], [1, 2, 1], [1, 1, 1]],
    16: [[0, 1, 0, 1, 0], [1, 1, 1, 1, 1], [0, 1, 2, 1, 0], [1, 1, 1, 1, 1], [0, 1, 0, 1, 0]],
}


def moves_from_matrix(matrix) -> np.ndarray:
    """(M, 2) moves (d_row, d_col) of a connection matrix (see the module docstring), or of 4,
    8 or 16 (CONNECTIONS)."""
    if isinstance(matrix, (int, np.integer)) and not isinstance(matrix, bool):
        if int(matrix) not in CONNECTIONS:
            raise PlanningInputError(f"no built-in connection set {matrix}; use "
                                     f"{', '.join(map(str, CONNECTIONS))} or a matrix")
        matrix = CONNECTIONS[int(matrix)]
    try:
        m = np.array(matrix, dtype=float)
    except (TypeError, ValueError):
        raise PlanningInputError("a connection matrix is a rectangular matrix of 0, 1 and one 2"
                                 ) from None
    if m.ndim != 2 or m.size == 0:
        raise PlanningInputError(f"a connection matrix is 2-D, not shape {m.shape}")
    bad = ~np.isin(m, (0.0, 1.0, 2.0))
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise PlanningInputError(f"connection matrix entry ({r}, {c}) = {m[r, c]:g}; entries "
                                 f"are 0 (no move), 1 (a move) or 2 (the robot, once)")
    robot = np.argwhere(m == 2.0)
    if len(robot) != 1:
        raise PlanningInputError(f"a connection matrix marks the robot's cell with one 2, "
                                 f"not {len(robot)}")
    ones = np.argwhere(m == 1.0)
    if not len(ones):
        raise PlanningInputError("the connection matrix allows no move (no 1)")
    # row r of the matrix is drawn top-down: the top row is +y
    return np.stack([robot[0, 0] - ones[:, 0], ones[:, 1] - robot[0, 1]], axis=1)


def load_connections(path) -> list[list[float]]:
    """A connection matrix from a text file: one row a line, entries separated by spaces or
    commas, drawn as moves_from_matrix reads it (top row +y); '#' starts a comment. Checked by
    moves_from_matrix: PlanningInputError naming the file otherwise."""
    path = Path(path)
    try:
        lines = [line.split("#", 1)[0].replace(",", " ").split() for line in
                 path.read_text().splitlines()]
        rows = [[float(v) for v in line] for line in lines if line]
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanningInputError(f"cannot read connection matrix {path}: {exc}") from None
    except ValueError as exc:
        raise PlanningInputError(f"{path}: a connection matrix holds numbers ({exc})") from None
    if not rows or len({len(r) for r in rows}) != 1:
        raise PlanningInputError(f"{path}: a connection matrix has rows of equal length, "
                                 f"not {[len(r) for r in rows] or 'none'}")
    try:
        moves_from_matrix(rows)
    except PlanningInputError as exc:
        raise PlanningInputError(f"{path}: {exc}") from None
    return rows


def move_footprints(moves: np.ndarray, factor: int = 1) -> list[np.ndarray]:
    """For each move, the (d_row, d_col) offsets of the map cells whose closed square the
    segment from the centre of lattice cell (0, 0) to the centre of lattice cell (d_row, d_col)
    meets, the lattice cells being factor x factor map cells (offsets from map cell (0, 0))."""
    a = np.full((len(moves), 2), factor / 2.0)
    seg, rows, cols = touched_cells(a, a + factor * moves[:, ::-1].astype(float))
    out = []
    for k in range(len(moves)):
        sel = seg == k
        out.append(np.unique(np.stack([rows[sel], cols[sel]], 1).astype(np.int64), axis=0))
    return out


def lattice_shape(grid: OccupancyMap, factor: int) -> tuple[int, int]:
    h, w = grid.shape
    return -(-h // factor), -(-w // factor)


def allowed_moves(grid: OccupancyMap, factor: int, moves: np.ndarray) -> np.ndarray:
    """(M, H', W'): move m from lattice node (r, c) meets no occupied map cell and stays on the
    map (H' x W' the lattice of factor x factor cells, partial ones at the far edges)."""
    hc, wc = lattice_shape(grid, factor)
    foot = move_footprints(moves, factor)
    pad = max(int(np.abs(f).max()) for f in foot) + 1
    free = np.pad(~grid.occupied, ((pad, pad + hc * factor), (pad, pad + wc * factor)),
                  constant_values=False)
    out = np.empty((len(moves), hc, wc), dtype=bool)
    for k, f in enumerate(foot):
        ok = np.ones((hc, wc), dtype=bool)
        for dr, dc in f:
            ok &= free[pad + dr: pad + dr + hc * factor: factor,
                       pad + dc: pad + dc + wc * factor: factor]
        out[k] = ok
    return out


def gauge_distance(moves: np.ndarray, d_rows, d_cols) -> np.ndarray:
    """The move set's free-space distance for displacements (d_rows, d_cols) in cells: the
    cheapest non-negative combination of moves (inf where none adds up to the displacement).
    The cost is a norm whose unit ball is the convex hull of the moves' unit vectors, so the
    cheapest combination uses the two angularly adjacent moves around the displacement."""
    vec = np.stack([moves[:, 1], moves[:, 0]], 1).astype(float)  # (x, y) = (col, row)
    ang = np.arctan2(vec[:, 1], vec[:, 0])
    _, first = np.unique(np.round(ang, 12), return_index=True)  # one move per direction,
    unit = vec[first] / np.linalg.norm(vec[first], axis=1, keepdims=True)  # by angle
    dx, dy = np.asarray(d_cols, float), np.asarray(d_rows, float)
    best = np.full(np.broadcast(dx, dy).shape, np.inf)
    for k, ua in enumerate(unit):
        # along one move
        along = np.isclose(ua[0] * dy - ua[1] * dx, 0.0, atol=1e-9) & (ua[0] * dx + ua[1] * dy > 0)
        best = np.where(along, np.minimum(best, np.hypot(dx, dy)), best)
        ub = unit[(k + 1) % len(unit)]
        det = ua[0] * ub[1] - ua[1] * ub[0]
        if det <= 1e-12:  # adjacent directions at pi or more apart span no cone
            continue
        alpha = (dx * ub[1] - dy * ub[0]) / det
        beta = (ua[0] * dy - ua[1] * dx) / det
        inside = (alpha >= -1e-12) & (beta >= -1e-12)
        best = np.where(inside, np.minimum(best, alpha + beta), best)
    return np.where((dx == 0) & (dy == 0), 0.0, best)


def astar_grid(allowed: np.ndarray, moves: np.ndarray, sources: dict[int, float],
               targets: dict[int, float], heuristic: np.ndarray,
               budget: Budget) -> tuple[list[int], float, int]:
    """The cheapest path on a lattice whose allowed moves are `allowed` (M, H, W): from one of
    `sources` (flat node -> cost to reach it) to one of `targets` (flat node -> cost from it to
    the goal). Returns the flat nodes, the cost and the nodes expanded; NoPath when every node
    reachable from the sources has been expanded."""
    m_count, h, w = allowed.shape
    free_move = [a.ravel().tobytes() for a in allowed]
    heur = heuristic.ravel().tolist()
    steps = [(k, int(dr) * w + int(dc), math.hypot(dr, dc)) for k, (dr, dc) in enumerate(moves)]
    goal = h * w  # the goal itself, one node past the lattice
    g = [math.inf] * (h * w + 1)
    parent = [-1] * (h * w + 1)
    closed = bytearray(h * w + 1)
    heur.append(0.0)
    heap = []
    for s, g0 in sources.items():
        if g0 < g[s]:
            g[s] = g0
            heapq.heappush(heap, (g0 + heur[s], -g0, s))
    expanded = 0
    while heap:
        _, neg_g, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = 1
        expanded += 1
        if u == goal:
            nodes = []
            u = parent[goal]
            while u >= 0:
                nodes.append(u)
                u = parent[u]
            return nodes[::-1], g[goal], expanded
        if expanded % 512 == 0:
            budget.check(expanded, expanded)
        gu = -neg_g
        if u in targets and gu + targets[u] < g[goal]:
            g[goal] = gu + targets[u]
            parent[goal] = u
            heapq.heappush(heap, (g[goal], -g[goal], goal))
        for k, off, cost in steps:
            if free_move[k][u]:
                v = u + off
                ng = gu + cost
                if ng < g[v] and not closed[v]:
                    g[v] = ng
                    parent[v] = u
                    heapq.heappush(heap, (ng + heur[v], -ng, v))
    raise NoPath(f"A*: no path on the {h} x {w} lattice with {m_count} moves: all {expanded} "
                 f"nodes reachable from the start are expanded and the goal is not among them")


def astar(space, start, goals, budget: Budget, rng=None, *, cell_size: float | None = None,
          connections=8) -> Search:
    """A* on `space` (an OccupancyMap) over a lattice cell_size map units apart (default 5 map
    cells); the path runs start -> lattice nodes -> goal."""
    if not isinstance(space, OccupancyMap):
        raise PlanningInputError("astar plans on 2-D occupancy maps only; in joint space use "
                                 "rrt, rrt-connect, rrt-star or prm")
    res = space.resolution
    size = 5 * res if cell_size is None else float(cell_size)
    factor = round(size / res)
    if factor < 1 or not math.isclose(factor * res, size, rel_tol=1e-9):
        raise PlanningInputError(f"astar: cell_size {size:g} must be a whole multiple of the "
                                 f"map's resolution {res:g}")
    moves = moves_from_matrix(connections)
    hc, wc = lattice_shape(space, factor)
    unit = factor * res

    def centre(node: int) -> np.ndarray:
        r, c = divmod(node, wc)
        return space.origin + unit * (np.array([c, r], dtype=float) + 0.5)

    def joins(which: str, p: np.ndarray) -> dict[int, float]:
        """The lattice nodes within unit / sqrt(2) of p that see it, with their distances."""
        base = np.floor((p - space.origin) / unit - 0.5).astype(int)
        cand = [(r, c) for r in (base[1], base[1] + 1) for c in (base[0], base[0] + 1)
                if 0 <= r < hc and 0 <= c < wc]
        nodes = [r * wc + c for r, c in cand]
        pts = np.array([centre(n) for n in nodes]).reshape(-1, 2)
        dist = np.linalg.norm(pts - p, axis=1)
        near = dist <= unit / math.sqrt(2.0) + 1e-9
        seen = np.zeros(len(nodes), dtype=bool)
        if near.any():
            seen[near] = space.motion_free(np.broadcast_to(p, (int(near.sum()), 2)), pts[near])
        out = {n: float(d) for n, d, ok in zip(nodes, dist, seen, strict=True) if ok}
        if not out:
            raise InvalidEndpoint(which, p, f"sees no A* lattice node of cell {unit:g} map "
                                            f"units near it; use a smaller cell_size")
        return out

    sources = joins("start", start)
    targets, goal_of = {}, {}
    for k, gp in enumerate(goals):
        for n, d in joins("goal", gp).items():
            if d < targets.get(n, math.inf):
                targets[n], goal_of[n] = d, k
    allowed = allowed_moves(space, factor, moves)
    rr, cc = np.mgrid[0:hc, 0:wc]
    heur = np.full((hc, wc), np.inf)
    for n, d in targets.items():
        tr, tc = divmod(n, wc)
        heur = np.minimum(heur, unit * gauge_distance(moves, tr - rr, tc - cc) + d)
    cells, _, expanded = astar_grid(allowed, moves, {n: d / unit for n, d in sources.items()},
                                    {n: d / unit for n, d in targets.items()},
                                    heur / unit, budget)
    path = np.vstack([start, [centre(n) for n in cells], goals[goal_of[cells[-1]]]])
    keep = np.ones(len(path), dtype=bool)  # an end on a lattice node: once
    keep[1:] = np.any(np.diff(path, axis=0) != 0, axis=1)
    return Search(path[keep], expanded, expanded, None)
