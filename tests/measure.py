"""How far a result is from its reference, on the scale of the quantity."""

from __future__ import annotations

import numpy as np


def relative_error(ours: np.ndarray, reference: np.ndarray) -> float:
    """max |ours − ref| over the scale of the quantity (its largest entry, at least 1)."""
    if ours.size == 0:
        return 0.0
    scale = max(1.0, float(np.max(np.abs(reference))))
    return float(np.max(np.abs(ours - reference))) / scale
