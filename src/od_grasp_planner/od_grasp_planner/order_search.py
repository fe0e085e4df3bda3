"""Grasp order planning: minimise the obstruction an order leaves in the way, exactly when it can.

Cost of an order (o_1 .. o_n) over an obstruction matrix M (n x n, M[i][j] = how much j
obstructs grasping i; diagonal ignored):

    J = sum_t sum_{s > t} M[o_t][o_s]  (+ sum_i M[i][n] when an unknown-obstacle column n is given)

Each object pays the obstruction of the objects still present when it is grasped. The unknown
obstacles are never removed, so every object pays its M[i][n] whatever the order: that term is a
constant, added to every cost and bound alike (it changes no decision). J is a linear ordering
problem (LOP, NP-hard); the solver is chosen by n:

- n <= BRUTE_FORCE_MAX_N (7): every permutation at once. A cached (n!, n^2) 0/1 table says for
  each permutation which ordered pairs (i before j) it contains, so the n! costs are one
  matrix-vector product with M's entries (720 x 36 at n = 6: a few microseconds) and the optimum
  is its minimum. Measured faster than any search at these sizes: the cost is numpy call overhead.
- larger n: a breadth-first branch and bound over the subset lattice, vectorised per layer (the
  subset dynamic programme with pruning). Layer k holds the sets S of k objects already removed,
  each with the cheapest cost f(S) of removing them first (two prefixes with the same set share
  every completion, so only the cheaper is kept: the DP recursion). Appending j to S costs
  ``row_R(j) = sum_{i in R, i != j} M[j][i]`` over the remaining set R = complement of S. The
  remaining set's cost to go (the LOP of R alone) is bounded from below by

      h(R) = PM(R) + min_{i in R} (excess_R(i) + TRI(R \\ {i}))

  with ``PM(R) = sum_{pairs {i, j} in R} min(M[i][j], M[j][i])`` (each pair pays at least its
  smaller entry), ``excess_R(i) = row_R(i) - sum_{j in R} min(M[i][j], M[j][i])`` (what the
  first object of R pays above that), and TRI(X) = the summed extras of a fixed edge-disjoint
  packing of 3-cycles inside X: where the cheaper directions of three pairs form a cycle
  (a before b, b before c, c before a), every order reverses at least one of them and pays at
  least the smallest of their three differences |M[x][y] - M[y][x]| on top of PM (edge-disjoint,
  so the extras add). States with f(S) + h(R) >= the incumbent are pruned; each layer costs a
  few array operations over (states x n), two blocked matrix products (the removed-set sums and
  triangle counts, then the triangles per object) and one scatter-min, so the search runs at
  numpy speed instead of one Python step per node. The subset DP alone (2^n n transitions, 21 M
  at n = 20) does not fit 100 ms in numpy; with the bound, 2 000 to 45 000 of the 2^20 subsets
  are expanded at n = 20 on random matrices (measured). The lower bound of the whole problem at any
  moment is ``min(incumbent, min over the live layer of f(S) + h(R))`` (every order passes
  through one state of each layer), so a search stopped by the time limit (or by the layer size
  limit) reports it: ``gap = cost - lower_bound`` (anytime beyond about n = 20).

First incumbent: the reference greedy order (repeatedly the remaining object with the smallest
row sum over the remaining objects), improved by adjacent swaps (swapping neighbours a, b changes
J by M[b][a] - M[a][b]); that order is returned whenever it is optimal (so the answer among equal
optima is the reference's). For pruning, and as the answer when the search cannot finish, it is
improved further by insertion moves (move one object to its best position; a move of the object
at position p to position q changes J by a sum of column-minus-row differences computed for all
p, q at once from cumulative sums), the standard LOP local search.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

_REL_EPS = 1e-12
BRUTE_FORCE_MAX_N = 7
# Largest n the subset search runs for (masks are int64); beyond it the incumbent and root bound.
SEARCH_MAX_N = 62
# The search stops (anytime answer) when a layer would hold more children than this.
MAX_CHILDREN_PER_LAYER = 4_000_000
# Rough cost of one child in a layer (measured 0.5-1 us on this machine when quiet), to stop
# before a layer that would overrun the time limit.
_SECONDS_PER_CHILD = 1.5e-6


@dataclass(frozen=True)
class OrderResult:
    """A grasp order: indices into the matrix rows, its cost J, whether it is proven optimal.

    ``lower_bound`` <= the optimal J (equal to ``cost`` when optimal); ``gap`` = cost - lower_bound.
    ``nodes_expanded`` counts the subsets expanded by the search (0 for brute force).
    """

    order: list[int]
    cost: float
    optimal: bool
    nodes_expanded: int
    lower_bound: float = -math.inf

    @property
    def gap(self) -> float:
        """cost - lower_bound (0 when proven optimal), in the units of M."""
        return 0.0 if self.optimal else float(self.cost - self.lower_bound)


def _split(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) matrix with zero diagonal and (n,) unknown column from an (n, n) or (n, n + 1) array."""
    m = np.asarray(matrix, dtype=float)
    if m.ndim != 2 or m.shape[1] not in (m.shape[0], m.shape[0] + 1):
        raise ValueError(f"obstruction matrix must be (n, n) or (n, n + 1), got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("obstruction matrix must be finite (no NaN or inf)")
    n = m.shape[0]
    square = m[:, :n].copy()
    np.fill_diagonal(square, 0.0)
    unknown = m[:, n].copy() if m.shape[1] == n + 1 else np.zeros(n)
    return square, unknown


@lru_cache(maxsize=64)
def _strict_upper(n: int) -> np.ndarray:
    return np.triu(np.ones((n, n), dtype=bool), 1)


def _permuted(square: np.ndarray, order: list[int]) -> np.ndarray:
    """square[np.ix_(order, order)] (C-ordered, so its sums match bit for bit) without np.ix_'s cost."""
    idx = np.asarray(order, dtype=np.intp)
    return square.ravel()[np.add.outer(idx * len(square), idx)]


def _cost(square: np.ndarray, order: list[int]) -> float:
    """J without the constant: the strict upper triangle of M permuted into the order (summed as
    np.triu(...).sum() would, bit for bit)."""
    p = _permuted(square, order)
    return float(np.where(_strict_upper(len(order)), p, 0.0).sum())


def order_cost(matrix: np.ndarray, order: list[int]) -> float:
    """J(order) (module docstring).

    Args:
        matrix: (n, n) or (n, n + 1) obstruction matrix.
        order: a permutation of range(n).
    Raises:
        ValueError: a bad matrix, or an order that is not a permutation of range(n).
    """
    square, unknown = _split(matrix)
    order = [int(i) for i in order]
    if sorted(order) != list(range(len(square))):
        raise ValueError(f"order must be a permutation of 0..{len(square) - 1}, got {order}")
    return _cost(square, order) + float(unknown.sum())


def _greedy(square: np.ndarray, remaining: list[int]) -> list[int]:
    """Greedy order of ``remaining``; row sums by numpy, updates and argmin (first minimum) on
    Python floats: the same arithmetic as numpy's elementwise updates, without its per-call cost."""
    remaining = list(remaining)
    rows = _permuted(square, remaining).sum(axis=1).tolist()
    columns = square.T.tolist()
    order = []
    while remaining:
        k = min(range(len(rows)), key=rows.__getitem__)
        i = remaining.pop(k)
        del rows[k]
        order.append(i)
        column = columns[i]
        rows = [r - column[j] for r, j in zip(rows, remaining, strict=True)]
    return order


def _improve_by_swaps(square: np.ndarray, order: list[int]) -> list[int]:
    order = list(order)
    m = square.tolist()
    improved = True
    while improved:
        improved = False
        for t in range(len(order) - 1):
            a, b = order[t], order[t + 1]
            if m[b][a] < m[a][b]:
                order[t], order[t + 1] = b, a
                improved = True
    return order


def _improve_by_insertions(square: np.ndarray, order: list[int], max_moves: int = 1000) -> list[int]:
    """Best single-object moves until none improves J (at most max_moves).

    In the permuted matrix P (P[a][b] = M[o_a][o_b]), moving the object at position p to q > p
    changes J by sum_{p < r <= q} (P[r][p] - P[p][r]); to q < p by sum_{q <= r < p} (P[p][r] - P[r][p]).
    """
    order = list(order)
    n = len(order)
    if n < 3:
        return order
    upper_mask = np.triu(np.ones((n, n), dtype=bool), 1)
    for _ in range(max_moves):
        p = _permuted(square, order)
        diff = p.T - p  # diff[p][r] = P[r][p] - P[p][r]
        csum = np.cumsum(diff, axis=1)  # csum[p][q] = sum_{r <= q} diff[p][r]
        diag = np.diagonal(csum)[:, None]
        # q > p: csum[p][q] - csum[p][p]; q < p: -(sum_{q <= r < p} diff[p][r]) = csum[p][q] - diff[p][q] - csum[p][p].
        delta = np.where(upper_mask, csum - diag, csum - diff - diag)
        np.fill_diagonal(delta, 0.0)
        k = int(np.argmin(delta))
        src, dst = divmod(k, n)
        if not delta[src, dst] < -_REL_EPS * (1.0 + np.abs(square).sum()):
            break
        item = order.pop(src)
        order.insert(dst, item)
    return order


@lru_cache(maxsize=BRUTE_FORCE_MAX_N + 1)
def _permutation_tables(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n!, n) permutations in lexicographic order and (n!, n * n) 0/1 'i before j' indicators."""
    perms = np.array(list(itertools.permutations(range(n))), dtype=np.intp).reshape(-1, n)
    before = np.zeros((len(perms), n, n))
    rows = np.arange(len(perms))
    for t in range(n):
        for s in range(t + 1, n):
            before[rows, perms[:, t], perms[:, s]] = 1.0
    return perms, before.reshape(len(perms), n * n)


def _brute_force_cost(square: np.ndarray) -> tuple[float, list[int]]:
    perms, before = _permutation_tables(len(square))
    costs = before @ square.ravel()
    k = int(np.argmin(costs))
    return float(costs[k]), perms[k].tolist()


def _triangle_packing(square: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge-disjoint 3-cycles of the cheaper directions: (T,) int64 bit masks and (T,) extras."""
    n = len(square)
    if n < 3:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    cheap = square < square.T  # cheap[a][b]: a before b is the strictly cheaper direction
    reverse = np.abs(square - square.T)  # cost of taking the other direction
    tri = np.array(list(itertools.combinations(range(n), 3)), dtype=np.intp)
    a, b, c = tri.T
    forward = cheap[a, b] & cheap[b, c] & cheap[c, a]
    backward = cheap[b, a] & cheap[c, b] & cheap[a, c]
    cyc = tri[forward | backward]
    if len(cyc) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    a, b, c = cyc.T
    extra = np.minimum(np.minimum(reverse[a, b], reverse[b, c]), reverse[c, a])
    used = np.zeros((n, n), dtype=bool)
    masks, extras = [], []
    for k in np.argsort(-extra, kind="stable").tolist():
        x, y, z = cyc[k].tolist()
        if used[x, y] or used[y, z] or used[x, z]:
            continue
        used[x, y] = used[y, x] = used[y, z] = used[z, y] = used[x, z] = used[z, x] = True
        masks.append((1 << x) | (1 << y) | (1 << z))
        extras.append(float(extra[k]))
    return np.array(masks, dtype=np.int64), np.array(extras)


@dataclass
class _Bounds:
    """Per-matrix constants of the layered search (module docstring)."""

    pmin: np.ndarray  # (n, n) min(M, M^T)
    excess_t: np.ndarray  # (n, n) (M - pmin)^T
    rowsum: np.ndarray  # (n,)
    pm_rowsum: np.ndarray  # (n,)
    excess_sum: np.ndarray  # (n,) row sums of M - pmin
    tri_masks: np.ndarray  # (T,) int64
    tri_extra: np.ndarray  # (T,)
    tri_incidence: np.ndarray  # (T, n) 0/1
    by_removed: np.ndarray  # (n, 2 n + T): [pmin | (M - pmin)^T | incidence^T], one product per layer

    @classmethod
    def of(cls, square: np.ndarray) -> _Bounds:
        n = len(square)
        pmin = np.minimum(square, square.T)
        excess = square - pmin
        masks, extra = _triangle_packing(square)
        bits = np.arange(n, dtype=np.int64)
        incidence = ((masks[:, None] >> bits[None, :]) & 1).astype(float)
        by_removed = np.ascontiguousarray(np.hstack([pmin, excess.T, incidence.T]))
        return cls(pmin, np.ascontiguousarray(excess.T), square.sum(axis=1), pmin.sum(axis=1), excess.sum(axis=1),
                   masks, extra, incidence, by_removed)

    def layer_terms(self, masks: np.ndarray, f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """For removed sets ``masks`` (s,) with costs f (s,): step costs row_R(j) (s, n) and child
        bounds f + row_R(j) + h(R without j) (s, n), inf where j is already removed."""
        removed = _BYTE_BITS[(masks[:, None] >> _BYTE_SHIFTS) & 255].reshape(len(masks), -1)[:, :n]
        bits = removed.astype(float)
        prod = _small_matmul(bits, self.by_removed)
        q, gd = prod[:, :n], prod[:, n : 2 * n]  # sum_{k in S} pmin[i][k], sum_{k in S} (M - pmin)[i][k]
        pm_r = 0.5 * np.einsum("ij,ij->i", 1.0 - bits, self.pm_rowsum - q)  # PM(R)
        term = self.excess_sum - gd  # excess_R(j)
        base = f + pm_r
        if len(self.tri_masks):
            inside = (prod[:, 2 * n :] == 0) * self.tri_extra  # (s, T): triangles inside R
            term -= _small_matmul(inside, self.tri_incidence)  # + TRI(R \ j) - TRI(R)
            base += inside.sum(axis=1)
        step = (self.rowsum - q) - gd
        child = base[:, None] + term
        child[removed] = np.inf
        return step, child


_BYTE_BITS = ((np.arange(256)[:, None] >> np.arange(8)[None, :]) & 1).astype(bool)  # (256, 8)
_BYTE_SHIFTS = np.arange(0, 64, 8, dtype=np.int64)[None, :]
_MATMUL_BLOCK_ROWS = 256


def _small_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (s, k) @ b (k, m) in blocks of _MATMUL_BLOCK_ROWS rows (one BLAS call per block).

    A single large call makes OpenBLAS start its threads, which on the shared 2-core machine cost
    up to 20x the single-threaded time (11 ms against 0.5 ms for 1500 x 42 @ 42 x 20, measured).
    """
    s = len(a)
    if s <= _MATMUL_BLOCK_ROWS:
        return a @ b
    blocks = -(-s // _MATMUL_BLOCK_ROWS)
    padded = np.zeros((blocks * _MATMUL_BLOCK_ROWS, a.shape[1]))
    padded[:s] = a
    return np.matmul(padded.reshape(blocks, _MATMUL_BLOCK_ROWS, -1), b).reshape(-1, b.shape[1])[:s]


def _search(
    square: np.ndarray, upper: float, tol: float, deadline: float
) -> tuple[list[int] | None, float, int, float]:
    """Layered branch and bound (module docstring).

    Returns (order or None when nothing beats ``upper``, its cost, states expanded, lower bound on
    the optimum; the bound is exact (= optimum) when the search completed).
    """
    n = len(square)
    bounds = _Bounds.of(square)
    masks, f = np.zeros(1, dtype=np.int64), np.zeros(1)
    layers: list[tuple[np.ndarray, np.ndarray]] = []  # (sorted masks, last object) per layer >= 1
    expanded = 0
    lower = -np.inf
    for depth in range(n):
        step, child = bounds.layer_terms(masks, f, n)
        layer_lower = float(child.min()) if child.size else np.inf
        lower = max(lower, min(layer_lower, upper))
        s_idx, j = np.nonzero(child < upper - tol)
        # Stop before a layer that would not fit: too many children, or past the deadline.
        predicted = time.perf_counter() + len(s_idx) * _SECONDS_PER_CHILD
        if len(s_idx) > MAX_CHILDREN_PER_LAYER or (depth > 0 and predicted > deadline):
            return None, upper, expanded, lower
        expanded += len(masks)
        if len(s_idx) == 0:
            return None, upper, expanded, upper  # everything pruned: the incumbent is optimal
        child_masks = masks[s_idx] | (np.int64(1) << j.astype(np.int64))
        child_f = f[s_idx] + step[s_idx, j]
        masks, inverse = np.unique(child_masks, return_inverse=True)
        f = np.full(len(masks), np.inf)
        np.minimum.at(f, inverse, child_f)
        last = np.zeros(len(masks), dtype=np.intp)
        win = child_f <= f[inverse]
        last[inverse[win]] = j[win]
        layers.append((masks, last))
    best = float(f[0])
    if best >= upper - tol:
        return None, upper, expanded, upper
    order, mask = [], (1 << n) - 1
    for layer_masks, last in reversed(layers):
        k = int(np.searchsorted(layer_masks, mask))
        item = int(last[k])
        order.append(item)
        mask ^= 1 << item
    return order[::-1], best, expanded, best


def plan_order(matrix: np.ndarray, time_limit_s: float = 0.1) -> OrderResult:
    """Minimum-cost grasp order (module docstring); anytime past ``time_limit_s``.

    Args:
        matrix: (n, n) or (n, n + 1) obstruction matrix (obstruction_analysis.ObstructionReport.matrix).
        time_limit_s: search budget in seconds (> 0).
    Returns:
        OrderResult; ``optimal`` is True when the order is proven to minimise J, else
        ``lower_bound`` bounds the optimum from below.
    Raises:
        ValueError: a bad matrix or a non-positive time limit.
    """
    if not time_limit_s > 0:
        raise ValueError(f"time_limit_s must be positive, got {time_limit_s!r}")
    deadline = time.perf_counter() + time_limit_s
    square, unknown = _split(matrix)
    n = len(square)
    constant = float(unknown.sum())
    if n == 0:
        return OrderResult([], constant, True, 0, constant)
    reference = _improve_by_swaps(square, _greedy(square, list(range(n))))
    ref_cost = _cost(square, reference)
    tol = _REL_EPS * (1.0 + np.abs(square).sum())
    if n <= BRUTE_FORCE_MAX_N:
        best, order = _brute_force_cost(square)
        if ref_cost <= best + tol:
            order, best = reference, ref_cost
        return OrderResult(order, best + constant, True, 0, best + constant)
    improved = _improve_by_insertions(square, reference)
    upper = min(ref_cost, _cost(square, improved))
    incumbent = reference if ref_cost <= upper else improved
    if n > SEARCH_MAX_N:
        lower = float(_Bounds.of(square).layer_terms(np.zeros(1, dtype=np.int64), np.zeros(1), n)[1].min())
        return OrderResult(incumbent, upper + constant, upper <= lower + tol, 0, min(lower, upper) + constant)
    found, cost, expanded, lower = _search(square, upper, tol, deadline)
    if found is not None:
        return OrderResult(found, cost + constant, True, expanded, cost + constant)
    optimal = upper <= lower + tol
    return OrderResult(incumbent, upper + constant, optimal, expanded, (upper if optimal else lower) + constant)
