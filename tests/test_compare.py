"""Delay, correlation and RMS difference against signals whose answers are known."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from bench.studies.agreement import compare_axes, correlation, delay_s


@given(st.floats(-0.3, 0.3))
def test_delay_of_a_shifted_smooth_signal(tau):
    dt = 0.01
    t = np.arange(0, 30, dt)
    def sig(tt):
        return np.sin(0.9 * tt) + 0.5 * np.sin(2.7 * tt + 1) + 0.2 * np.sin(5.1 * tt)
    assert delay_s(sig(t - tau), sig(t), dt) == pytest.approx(tau, abs=2e-3)


def test_constant_signal_has_no_delay_or_correlation():
    x = np.ones(100)
    assert delay_s(x, np.arange(100.0), 0.01) is None
    assert correlation(x, np.arange(100.0)) is None


def test_compare_axes_values():
    dt = 0.01
    t = np.arange(0, 10, dt)
    ref = np.stack([np.sin(t), np.cos(t)], axis=1)
    x = ref + np.array([0.1, 0.0])
    out = compare_axes(x, ref, dt, ("x", "y"), "m/s^2")
    assert out["x"]["rms_diff [m/s^2]"] == pytest.approx(0.1)
    assert out["y"]["rms_diff [m/s^2]"] == 0.0
    assert out["x"]["correlation"] == pytest.approx(1.0)
    assert out["x"]["delay [s]"] == pytest.approx(0.0, abs=1e-6)


def test_a_peak_at_the_edge_of_the_search_window_is_no_delay():
    """Two unrelated signals (or a lag beyond the window) peak at +-max_lag: that is the edge
    of the search, not a measured delay (issue 15: 'delay -0.5 s at correlation 0.05')."""
    from bench.studies.agreement import delay_and_reason

    dt = 0.01
    t = np.arange(0, 30, dt)
    ref = np.sin(0.3 * t)
    lag, why = delay_and_reason(np.sin(0.3 * (t - 1.2)), ref, dt, max_lag_s=0.5)
    assert lag is None and "edge of the +-0.5 s search window" in why
    out = compare_axes(np.sin(0.3 * (t - 1.2))[:, None], ref[:, None], dt, ("x",), "m")
    assert out["x"]["delay [s]"] is None and "edge" in out["x"]["delay_note"]
