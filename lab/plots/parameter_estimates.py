"""Parameter estimates over time against their true values, for any adaptive or identifying law.

Drawn as each estimate's error relative to its truth, 100 (θ̂_i − θ_i) / θ_i [%], so that
parameters of different units and sizes share one axis and convergence reads as every line
going to 0; a truth that changes (a payload picked up) is given per sample.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes

COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def relative_error_pct(estimates: np.ndarray, truths: np.ndarray) -> np.ndarray:
    """100 (θ̂ − θ) / |θ| [%], shape (N, P), from estimates (N, P) and truths (P,) or (N, P)."""
    estimates = np.asarray(estimates, dtype=float)
    truths = np.broadcast_to(np.asarray(truths, dtype=float), estimates.shape)
    return np.asarray(100.0 * (estimates - truths) / np.abs(truths))


def draw_parameter_estimates(
    axes: Axes,
    t_s: np.ndarray,
    estimates: np.ndarray,
    truths: np.ndarray,
    names: Sequence[str],
    limit_pct: float = 100.0,
) -> None:
    """Each estimate's relative error over time, clipped to ±``limit_pct`` for the axis.

    Args:
        axes: Where to draw.
        t_s: Sample times [s], shape (N,).
        estimates: θ̂ at each sample, shape (N, P).
        truths: θ, shape (P,) or (N, P) (a truth that changes during the run).
        names: A label per parameter, P of them.
        limit_pct: The axis shows ±this [%].
    """
    error = relative_error_pct(estimates, truths)
    for i, name in enumerate(names):
        axes.plot(t_s, error[:, i], color=COLORS[i % len(COLORS)], linewidth=1.1, label=name)
    axes.axhline(0.0, color="#777777", linewidth=0.8, linestyle="--")
    axes.set_ylim(-limit_pct, limit_pct)
    axes.set_ylabel("(θ̂ − θ)/θ [%]", fontsize=8)
    axes.legend(loc="upper right", fontsize=6, frameon=False, ncol=min(3, len(names)))
    axes.tick_params(labelsize=7)
