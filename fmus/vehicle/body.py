"""Body geometry: the radius profile along the axis and the planing stations.

Positions along the axis are `s`, metres aft of the cavitator (docs/conventions.md). The
profile is piecewise linear through knots (s_j, R_j); the paper gives only the diameter and
the length, so the default shape (a cone from the cavitator disk to the full radius at
s = 0.3 m, then a cylinder) is an assumption, documented in docs/vehicle.md.
"""

from __future__ import annotations

import numpy as np

from ..common.errors import ModelInputError

DEFAULT_STATION_SPAN = (0.3, 0.8)
"""Axial span covered by the planing sections by default: the cylindrical afterbody, m."""
DEFAULT_STATION_COUNT = 20


def section_centres(k: int = DEFAULT_STATION_COUNT, s0: float = DEFAULT_STATION_SPAN[0],
                    s1: float = DEFAULT_STATION_SPAN[1]) -> tuple[float, ...]:
    """Centres of k equal sections spanning s0..s1 (the cavity's default station layout)."""
    ds = (s1 - s0) / k
    return tuple(s0 + (i + 0.5) * ds for i in range(k))


def check_profile(knots_s: np.ndarray, knots_r: np.ndarray) -> None:
    if knots_s.ndim != 1 or knots_s.shape != knots_r.shape or knots_s.size < 2:
        raise ModelInputError(
            f"body profile: knots s {knots_s.tolist()} and radii {knots_r.tolist()} must be "
            "1-D of equal length >= 2")
    if not (np.all(np.isfinite(knots_s)) and np.all(np.isfinite(knots_r))):
        raise ModelInputError(f"body profile knots must be finite: s {knots_s.tolist()}, "
                              f"r {knots_r.tolist()}")
    if np.any(np.diff(knots_s) <= 0.0):
        raise ModelInputError(f"body profile knots s {knots_s.tolist()} must increase strictly")
    if np.any(knots_r < 0.0):
        raise ModelInputError(f"body profile radii {knots_r.tolist()} must be >= 0")


def profile_radius(s: np.ndarray, knots_s: np.ndarray, knots_r: np.ndarray) -> np.ndarray:
    """Body radius at positions s (inside the knot range), m."""
    return np.interp(s, knots_s, knots_r)


def profile_slope(s: np.ndarray, knots_s: np.ndarray, knots_r: np.ndarray) -> np.ndarray:
    """dR/ds at positions s. At a knot the slope of the segment aft of it is used (a
    station exactly on a knot belongs to the section behind it)."""
    s = np.asarray(s, dtype=float)
    seg = np.searchsorted(knots_s, s, side="right") - 1
    seg = np.minimum(np.maximum(seg, 0), knots_s.size - 2)  # np.clip, without its overhead
    return (knots_r[seg + 1] - knots_r[seg]) / (knots_s[seg + 1] - knots_s[seg])


def gradient_matrices(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(D1, D2), K x K, with D1 @ q ~ dq/ds and D2 @ q ~ d2q/ds2 at the stations s.

    Three-point Lagrange formulas on the (possibly uneven) station grid: second-order
    first derivatives everywhere (one-sided at the ends), second derivatives exact for
    quadratics in the interior; at an end the neighbour's row is reused. With fewer than
    three stations the derivatives are zero (nothing to difference).
    """
    k = s.size
    d1 = np.zeros((k, k))
    d2 = np.zeros((k, k))
    if k < 3:
        return d1, d2
    for i in range(k):
        j = min(max(i - 1, 0), k - 3)  # the three points j, j+1, j+2 around i
        p = s[j:j + 3]
        x = s[i]
        for m in range(3):
            others = [p[n] for n in range(3) if n != m]
            den = (p[m] - others[0]) * (p[m] - others[1])
            d1[i, j + m] = ((x - others[0]) + (x - others[1])) / den
            d2[i, j + m] = 2.0 / den
    return d1, d2
