"""Seeded Gaussian sensor noise, drawn in blocks."""

from __future__ import annotations

import numpy as np

#: Noise samples drawn per numpy call.
NOISE_BLOCK = 1000


class BlockNoise:
    """Gaussian noise of one width, drawn :data:`NOISE_BLOCK` samples per numpy call: a call
    per control period would cost more than the physics (and drop the GIL a thousand times a
    second).

    Args:
        seed: Seed of the generator (the same seed gives the same samples).
        width: Values per sample.
    """

    def __init__(self, seed: int, width: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._width = width
        self._block = np.zeros((0, width))
        self._index, self._std = 0, 0.0

    def sample(self, std: float) -> np.ndarray:
        """One sample of standard deviation ``std``, shape (width,)."""
        if self._index >= len(self._block) or self._std != std:
            self._block = self._rng.normal(0.0, std, (NOISE_BLOCK, self._width))
            self._index, self._std = 0, std
        sample = self._block[self._index]
        self._index += 1
        return sample
