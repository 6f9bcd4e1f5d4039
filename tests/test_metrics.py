"""Contract v1 metrics on hand-made signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afdsc.metrics import MetricWindow, median_metrics, robot_metrics, settling_time

TS = 0.001
T = np.arange(20001) * TS


def run(error, torque=None):
    ref = np.zeros((len(T), 3))
    torque = np.zeros((len(T), 2)) if torque is None else torque
    return robot_metrics(T, ref + error, ref, torque)


def test_constant_and_sinusoidal_errors():
    error = np.zeros((len(T), 3))
    error[:, 0] = 0.002
    error[:, 1] = 0.003 * np.sin(2 * math.pi * T)
    m = run(error)
    assert m["max_error"]["x"] == pytest.approx(0.002) and m["rms_error"]["x"] == pytest.approx(0.002)
    assert m["max_error"]["y"] == pytest.approx(0.003, rel=1e-6)
    assert m["rms_error"]["y"] == pytest.approx(0.003 / math.sqrt(2), rel=1e-3)
    assert m["max_error"]["theta"] == 0.0


def test_heading_error_is_wrapped():
    error = np.zeros((len(T), 3))
    error[:, 2] = 2 * math.pi + 0.001
    assert run(error)["max_error"]["theta"] == pytest.approx(0.001, abs=1e-9)


def test_window_excludes_the_transient_but_settling_counts_from_zero():
    error = np.zeros((len(T), 3))
    error[T < 0.5, 0] = 0.05  # big until 0.5 s, then zero
    m = run(error)
    assert m["max_error"]["x"] == 0.0
    assert m["settling_time_s"] == pytest.approx(0.5)


def test_settling_time_needs_the_error_to_stay_inside():
    t = np.arange(10) * 1.0
    e = np.zeros((10, 3))
    e[[0, 1, 5], 0] = 0.02
    assert settling_time(t, e, 0.01) == 6.0
    e[9, 1] = 0.02
    assert settling_time(t, e, 0.01) is None
    assert settling_time(t, np.zeros((10, 3)), 0.01) == 0.0


def test_torque_metrics():
    torque = np.ones((len(T), 2)) * 3.0
    torque[:, 1] = np.where(np.arange(len(T)) % 2 == 0, 1.0, -1.0)  # flips every period
    m = run(np.zeros((len(T), 3)), torque)
    assert m["peak_torque_nm"] == 3.0
    # ∫(9 + 1) dt over [2, 20] s
    assert m["effort"] == pytest.approx(10.0 * 18.0, rel=1e-3)
    # |Δτ|: 0 on the right wheel, 2 on the left, mean 1
    assert m["chattering"] == pytest.approx(1.0)


def test_median_over_seeds_treats_never_settling_as_infinite():
    a = {"seed": 0, "max_error": {"x": 1.0}, "settling_time_s": 0.3}
    b = {"seed": 1, "max_error": {"x": 3.0}, "settling_time_s": None}
    c = {"seed": 2, "max_error": {"x": 2.0}, "settling_time_s": 0.5}
    m = median_metrics([a, b, c])
    assert m["max_error"]["x"] == 2.0 and m["settling_time_s"] == 0.5
    assert median_metrics([b, b, a])["settling_time_s"] is None


def test_window_is_validated():
    with pytest.raises(ValueError, match="end"):
        MetricWindow(start=2.0, end=1.0)
