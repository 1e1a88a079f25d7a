"""Shape handling shared by the public array functions."""

from __future__ import annotations

import numpy as np


def as_state_batch(x: np.ndarray, n_robots: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """``(..., n, 9)`` -> a C-contiguous float64 ``(B, n, 9)`` view/copy and the leading shape."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (n_robots, 9):
        raise ValueError(f"state must have shape (..., {n_robots}, 9) for this scenario, got {arr.shape}")
    lead = arr.shape[:-2]
    return np.ascontiguousarray(arr.reshape((-1, n_robots, 9))), lead
