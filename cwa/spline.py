"""Peak acceleration of the cubic-spline interpolant of a uniformly sampled demand.

A platform driver that runs the CWA at the data rate and interpolates its poses to a finer
servo grid with a not-a-knot cubic spline (``scipy.interpolate.CubicSpline``'s default; the
bench does this, ``bench.drive.resample``) executes the spline's acceleration, not the
CWA's. The two differ where the demand has a kink in rate: the release of the tilt-rate
limiter is a step in tilt rate (in continuous time too), whose acceleration the CWA's own
finite difference puts at ``step / (2 dt)`` while the C2 spline through the samples rings
to 2-3 times that (measured: roll 0.58 of the Table 2.5 limit by the CWA's central
difference, 1.42 by the spline, superslide SS4 at 50 Hz).

The spline's second derivative is linear between knots, so its largest magnitude over the
whole record is the largest one at a knot: ``M_k``. For uniform spacing h the not-a-knot
conditions (third derivative continuous at the second and the second-last knot) reduce to
``M_1 = r_1 / 6`` and ``M_{N-2} = r_{N-2} / 6`` with ``r_k = 6 (y_{k+1} - 2 y_k + y_{k-1}) / h^2``;
the interior ``M_{k-1} + 4 M_k + M_{k+1} = r_k`` is a constant tridiagonal system (Thomas
algorithm, O(N)), and ``M_0 = 2 M_1 - M_2``, ``M_{N-1} = 2 M_{N-2} - M_{N-3}``. N = 3 is one
parabola, N <= 2 a line (as scipy). Tested against ``CubicSpline(t, y)(t, 2)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .errors import InputError


@njit(cache=True, nogil=True)
def peak_acc_1d(y, h, cp, d):  # pragma: no cover - compiled
    """max_k |M_k| of the not-a-knot cubic spline through y (N,) at spacing h [s].
    ``cp``, ``d``: scratch of length >= N."""
    N = y.shape[0]
    if N <= 2:
        return 0.0
    ih2 = 1.0 / (h * h)
    if N == 3:
        return abs(y[2] - 2.0 * y[1] + y[0]) * ih2
    M1 = (y[2] - 2.0 * y[1] + y[0]) * ih2
    Mn = (y[N - 1] - 2.0 * y[N - 2] + y[N - 3]) * ih2
    n = N - 4  # unknowns M_2 .. M_{N-3}
    if n == 0:
        return max(abs(2.0 * M1 - Mn), abs(M1), abs(Mn), abs(2.0 * Mn - M1))
    # forward sweep (Thomas) for M_{k-1} + 4 M_k + M_{k+1} = r_k, k = 2 .. N-3
    for i in range(n):
        k = i + 2
        r = 6.0 * (y[k + 1] - 2.0 * y[k] + y[k - 1]) * ih2
        if i == 0:
            r -= M1
        if i == n - 1:
            r -= Mn
        if i == 0:
            cp[i] = 0.25
            d[i] = r * 0.25
        else:
            den = 1.0 / (4.0 - cp[i - 1])
            cp[i] = den
            d[i] = (r - d[i - 1]) * den
    # back substitution; d becomes M_2 .. M_{N-3}
    for i in range(n - 2, -1, -1):
        d[i] -= cp[i] * d[i + 1]
    peak = max(abs(M1), abs(Mn), abs(2.0 * M1 - d[0]), abs(2.0 * Mn - d[n - 1]))
    for i in range(n):
        if abs(d[i]) > peak:
            peak = abs(d[i])
    return peak


@njit(cache=True, nogil=True)
def _peak_acc_rows(Y, h, out):  # pragma: no cover - compiled
    N = Y.shape[1]
    cp = np.empty(N)
    d = np.empty(N)
    for i in range(Y.shape[0]):
        out[i] = peak_acc_1d(Y[i], h, cp, d)


def peak_acceleration(y, dt: float) -> np.ndarray:
    """Largest |second derivative| of the not-a-knot cubic spline through ``y`` (..., N)
    sampled every ``dt`` seconds, per leading index (units of y per s^2)."""
    y = np.asarray(y, dtype=float)
    if y.ndim < 1 or y.shape[-1] < 1:
        raise InputError(f"need samples along the last axis, got shape {y.shape}")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"sample time dt must be > 0 s, got {dt!r}")
    if not np.all(np.isfinite(y)):
        raise InputError("samples must be finite")
    Y = np.ascontiguousarray(y.reshape(-1, y.shape[-1]))
    out = np.empty(Y.shape[0])
    _peak_acc_rows(Y, float(dt), out)
    return out.reshape(y.shape[:-1])
