"""Amplitude and phase of known frequencies in a sampled signal (least squares), e.g. a force ripple."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HarmonicFit:
    """signal ~ mean + sum_k amplitude[k] cos(omega[k] t + phase[k]) (per column of the signal)."""

    mean: np.ndarray
    amplitude: np.ndarray  # (frequencies, columns), units of the signal
    phase: np.ndarray  # (frequencies, columns), rad


def fit_harmonics(t: np.ndarray, signal: np.ndarray, omegas: list[float]) -> HarmonicFit:
    """Least-squares fit of a constant and cos/sin pairs at the angular frequencies ``omegas`` (rad/s).

    ``signal`` has shape (len(t),) or (len(t), columns). Fit every frequency present in the signal
    at once (a strong component left out leaks into the others unless the window holds whole
    periods of it).
    """
    t = np.asarray(t, float)
    y = np.asarray(signal, float)
    if y.shape[0] != t.size:
        raise ValueError(f"signal has {y.shape[0]} samples, t has {t.size}")
    columns = [np.ones_like(t)] + [f(w * t) for w in omegas for f in (np.cos, np.sin)]
    c = np.linalg.lstsq(np.column_stack(columns), y.reshape(t.size, -1), rcond=None)[0]
    a, b = c[1::2], c[2::2]  # a cos + b sin = A cos(w t + phi) with A = hypot(a, b), phi = atan2(-b, a)
    return HarmonicFit(mean=c[0], amplitude=np.hypot(a, b), phase=np.arctan2(-b, a))
