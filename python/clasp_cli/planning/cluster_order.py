"""The order a stop's clusters are served in: the one that minimises the arm's total travel
time from where it is through every scan pose (an open path: the stop ends at the last).

A stop has a handful of clusters, so the order is exact (Held-Karp's dynamic programme over
subsets) up to EXACT_MAX of them; beyond, the nearest next pose each time.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

EXACT_MAX = 10  # 2^10 subsets x 10 x 10: a few tens of ms in Python


def travel_order(from_start: np.ndarray, between: np.ndarray) -> list[int]:
    """The visiting order of n poses: `from_start[j]`, the time from the arm's pose to pose j;
    `between[i, j]`, from pose i to pose j."""
    n = len(from_start)
    if n <= 1:
        return list(range(n))
    if n > EXACT_MAX:
        return _nearest_next(from_start, between)
    # best[(subset, j)]: the least time to visit the subset's poses, ending at j, and the pose before j
    best = {(1 << j, j): (float(from_start[j]), -1) for j in range(n)}
    for size in range(2, n + 1):
        for members in combinations(range(n), size):
            subset = sum(1 << j for j in members)
            for j in members:
                rest = subset & ~(1 << j)
                best[(subset, j)] = min((best[(rest, i)][0] + float(between[i, j]), i) for i in members if i != j)
    full = (1 << n) - 1
    j = min(range(n), key=lambda j: best[(full, j)][0])
    order, subset = [], full
    while j != -1:
        order.append(j)
        j, subset = best[(subset, j)][1], subset & ~(1 << j)
    return order[::-1]


def _nearest_next(from_start: np.ndarray, between: np.ndarray) -> list[int]:
    left = set(range(len(from_start)))
    j = int(np.argmin(from_start))
    order = [j]
    left.remove(j)
    while left:
        j = min(left, key=lambda k: between[j, k])
        order.append(j)
        left.remove(j)
    return order


def order_time(order: list[int], from_start: np.ndarray, between: np.ndarray) -> float:
    """The total travel time of visiting the poses in this order."""
    if not order:
        return 0.0
    return float(from_start[order[0]] + sum(between[a, b] for a, b in zip(order, order[1:])))
