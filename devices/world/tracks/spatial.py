"""Pairs of points closer than a radius, by bucketing into a grid of that size.

The load-time checks compare every part of the line with every other; a
bucket grid keeps that near-linear in the length of the track instead of
quadratic (a 60 m course has 6,000 samples at 10 mm).
"""

from __future__ import annotations

import numpy as np

_NEIGHBOURS = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)]


def near_pairs(
    points: np.ndarray, centres: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j) of every points[i] within `radius` of centres[j]."""
    cell = np.floor(points / radius).astype(np.int64)
    # one integer key per cell; the offset keeps keys of negative cells distinct
    span = int(np.abs(cell).max(initial=0)) + 4
    key = (cell[:, 0] + span) * (4 * span) + (cell[:, 1] + span)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    home = np.floor(centres / radius).astype(np.int64)
    found_i, found_j = [], []
    for dx, dy in _NEIGHBOURS:
        probe = (home[:, 0] + dx + span) * (4 * span) + (home[:, 1] + dy + span)
        lo = np.searchsorted(sorted_key, probe, side="left")
        hi = np.searchsorted(sorted_key, probe, side="right")
        counts = hi - lo
        total = int(counts.sum())
        if total == 0:
            continue
        j = np.repeat(np.arange(centres.shape[0]), counts)
        first = np.repeat(lo - (np.cumsum(counts) - counts), counts)
        i = order[np.arange(total) + first]
        found_i.append(i)
        found_j.append(j)
    if not found_i:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    i, j = np.concatenate(found_i), np.concatenate(found_j)
    d2 = ((points[i] - centres[j]) ** 2).sum(axis=1)
    keep = d2 <= radius * radius
    return i[keep], j[keep]
