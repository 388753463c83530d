"""Peak acceleration of the not-a-knot cubic-spline interpolant (cwa.spline) against scipy's
CubicSpline, and its use in the envelope (cwa.envelope(..., spline=True))."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

import cwa
from cwa.errors import InputError
from cwa.spline import peak_acceleration


def scipy_peak(y, dt):
    N = y.shape[-1]
    if N < 2:
        return np.zeros(y.shape[:-1])
    t = np.arange(N) * dt
    return np.abs(CubicSpline(t, y, axis=-1)(t, 2)).max(axis=-1)


@given(N=st.integers(1, 60), dt=st.sampled_from([0.001, 0.01, 0.02]),
       seed=st.integers(0, 2**32 - 1))
def test_equals_scipy_not_a_knot(N, dt, seed):
    y = np.random.default_rng(seed).normal(size=(4, N))
    ref = scipy_peak(y, dt)
    np.testing.assert_allclose(peak_acceleration(y, dt), ref, rtol=1e-9,
                               atol=1e-9 * max(1.0, float(ref.max(initial=0.0))))


def test_exact_for_a_cubic_and_a_kink():
    dt = 0.02
    t = np.arange(200) * dt
    # a cubic is reproduced exactly by the not-a-knot spline: peak |y''| = max |6 a t + 2 b|
    a, b = 0.3, -0.7
    y = a * t ** 3 + b * t ** 2 + 0.1 * t
    assert peak_acceleration(y, dt) == pytest.approx(max(abs(2 * b), abs(6 * a * t[-1] + 2 * b)),
                                                     rel=1e-9)
    # a step of dv in rate (a ramp that stops) rings: the spline's peak is well above the
    # central difference dv / (2 dt) -- the reason the tuner checks the spline
    dv = 2.0
    ramp = np.minimum(t, 2.0) * dv
    assert peak_acceleration(ramp, dt) > 1.5 * dv / (2 * dt)


def test_bad_input():
    with pytest.raises(InputError):
        peak_acceleration(np.array([0.0, np.nan, 1.0]), 0.01)
    with pytest.raises(InputError):
        peak_acceleration(np.zeros(5), 0.0)


def test_envelope_spline_equals_cubic_spline_of_run():
    """The kernel's in-pass peak equals scipy's spline through the recorded poses, and the
    rest of the envelope is unchanged by asking for it."""
    rng = np.random.default_rng(3)
    N, dt = 1500, 0.02
    t = np.arange(N) * dt
    ramp = np.minimum(t, 2.0) / 2.0
    f = np.zeros((N, 3))
    f[:, 2] = -9.80665
    # a sustained surge of 3 m/s^2, switched with 0.3 s ramps: the tilt follows at the
    # tilt-rate limit and is released when it has caught up
    f[:, 0] = 3.0 * np.clip((t - 2.0) / 0.3, 0, 1) * np.clip((14.0 - t) / 0.3, 0, 1)
    f[:, 1] = rng.normal(0, 0.3, N) * ramp
    w = 0.05 * np.sin(1.3 * t)[:, None] * ramp[:, None] * np.array([1.0, 0.5, 0.2])
    sets = [cwa.load(n) for n in ("ST", "TRA", "OP")]
    res = cwa.run(f, w, dt, sets)
    assert res.tilt_limited.any()
    env = cwa.washout.envelope(f, w, dt, sets, spline=True)
    np.testing.assert_allclose(env.acc_spline_absmax, scipy_peak(np.moveaxis(res.pose, 1, 2), dt),
                               rtol=1e-9)
    env0 = cwa.washout.envelope(f, w, dt, sets)
    assert env0.acc_spline_absmax is None
    for k in ("pos_max", "pos_min", "vel_absmax", "acc_absmax", "tilt_limited_samples"):
        assert np.array_equal(getattr(env, k), getattr(env0, k))
    # on the tilt channels the spline rings above the CWA's own finite difference
    assert np.all(env.acc_spline_absmax[:, 4] > 1.5 * env.acc_absmax[:, 4])  # pitch tilt
