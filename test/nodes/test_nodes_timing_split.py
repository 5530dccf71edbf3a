"""bench/hil_timing.py's lateness split: the counters it reads and the window arithmetic it classifies with."""
from __future__ import annotations

import importlib.util
import os
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _bench():
    spec = importlib.util.spec_from_file_location("hil_timing", os.path.join(REPO, "bench", "hil_timing.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_growth_in_windows_brackets_each_window_by_the_samples_around_it():
    b = _bench()
    samples = np.array([[0.00, 0.0], [0.01, 0.0], [0.02, 2e-3], [0.03, 2e-3], [0.04, 5e-3]])
    start = np.array([0.001, 0.011, 0.021, 0.031])
    end = start + 0.002
    grown = b.growth_in_windows(samples, start, end)
    np.testing.assert_allclose(grown, [0.0, 2e-3, 0.0, 3e-3])
    assert b.growth_in_windows(np.empty((0, 2)), start, end).tolist() == [0.0] * 4
    # the steal classification is the same bracket, as a yes/no
    assert b.steal_in_windows(samples, start, end).tolist() == [False, True, False, True]


def test_runqueue_wait_of_a_process_is_read_and_does_not_decrease():
    b = _bench()
    first = b.runqueue_wait_s(os.getpid())
    if np.isnan(first):  # kernels without schedstat: the benchmark then says so per run
        return
    t_end = time.perf_counter() + 0.05
    while time.perf_counter() < t_end:
        pass
    assert 0.0 <= first <= b.runqueue_wait_s(os.getpid())
    assert np.isnan(b.runqueue_wait_s(2**22 + 12345))  # no such process
