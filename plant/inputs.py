"""Simple cart motions for tests, benchmarks and demonstrations."""

from __future__ import annotations

import numpy as np

from flatbeam.common.errors import InputError


def smoothstep_cart(start: float, end: float, duration: float):
    """Rest-to-rest cart motion from start to end in duration seconds, then held.

    The degree-7 smoothstep S(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 has zero
    first to third derivatives at both ends, so f, f', f'' are continuous. It is
    not a flat-output plan: the beam keeps vibrating after the move.
    Returns a callable t -> (f, f_t, f_tt).
    """
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"duration = {duration!r}: must be a finite number > 0 (seconds)")
    jump = end - start

    def cart(t):
        s = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
        S = s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)
        S_s = s**3 * (140 - 420 * s + 420 * s**2 - 140 * s**3)
        S_ss = s**2 * (420 - 1680 * s + 2100 * s**2 - 840 * s**3)
        return start + jump * S, jump * S_s / duration, jump * S_ss / duration**2

    return cart
