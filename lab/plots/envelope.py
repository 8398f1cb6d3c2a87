"""Long traces thinned for drawing without losing a peak: the min–max envelope.

A report axes is some 700 px wide; a 6 s trace at 1 kHz has 6000 samples per line, and Agg
spends its time on the segments that land on the same pixel column. Keeping, of every bucket of
consecutive samples, the smallest and the largest (in their time order) draws the same picture
at the axes' resolution — a spike, a chattering torque's band, the largest error are all kept —
from a few points per pixel column.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

#: Points per line a report draws at most (two per pixel column of a 750 px wide axes).
REPORT_LINE_POINTS = 1500


def min_max_envelope(
    t_s: ArrayLike, values: ArrayLike, max_points: int = REPORT_LINE_POINTS
) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) thinned to at most ``max_points`` samples (a few more for a ragged last bucket):
    the smallest and the largest sample of each bucket of consecutive ones, in time order.

    Every bucket's minimum and maximum are kept exactly, so are the trace's. A trace of at most
    ``max_points`` samples is returned as it is.

    Args:
        t_s: Sample times [s], shape (N,).
        values: One sample per time, shape (N,).
        max_points: The most points wanted, ≥ 2.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(values, dtype=float)
    n = len(y)
    if n <= max_points:
        return t, y
    size = -(-n // (max(max_points, 2) // 2))  # samples per bucket, rounded up
    whole = (n // size) * size
    indices = [_bucket_extremes(y[:whole].reshape(-1, size), 0, size)]
    if whole < n:
        indices.append(_bucket_extremes(y[whole:].reshape(1, -1), whole, n - whole))
    index = np.concatenate(indices)
    return t[index], y[index]


def _bucket_extremes(buckets: np.ndarray, offset: int, size: int) -> np.ndarray:
    """The indices of each row's minimum and maximum, earlier first, rows in order."""
    low, high = np.argmin(buckets, axis=1), np.argmax(buckets, axis=1)
    start = offset + size * np.arange(len(buckets))
    pairs = np.stack([np.minimum(low, high), np.maximum(low, high)], axis=1) + start[:, None]
    return pairs.ravel()
