# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The verdict behind /diagnostics (scrpe_ros.correction.health), on a clock the test drives."""

from types import SimpleNamespace

import numpy as np
import pytest
from scrpe_ros.correction.health import ERROR, HealthLimits, OK, StreamHealth, WARN


def correction(position_error: float, orientation_error: float):
    return SimpleNamespace(position_error=np.float64(position_error),
                           orientation_error=np.float64(orientation_error))


LIMITS = HealthLimits(warn_position_error=0.005, warn_orientation_error=0.01,
                      stale_timeout=1.0)


def test_ok_while_fed_with_the_latest_and_the_largest_errors():
    health = StreamHealth(LIMITS, now=100.0)
    for k, error in enumerate([0.001, 0.003, 0.002]):
        health.accept(correction(error, 0.004), now=100.1 + 0.1 * k)
    report = health.report(now=100.5)
    assert (report.level, report.accepted, report.rejected) == (OK, 3, 0)
    assert report.rate_hz == pytest.approx(6.0)
    assert report.position_error == 0.002 and report.max_position_error == 0.003
    assert report.state_age == pytest.approx(0.2)
    health.accept(correction(0.0015, 0.001), now=100.6)
    report = health.report(now=101.0)
    # The largest is since start, the latest the last state's.
    assert (report.position_error, report.max_position_error) == (0.0015, 0.003)
    assert report.max_orientation_error == 0.004
    assert dict(report.values())['max_position_error_m'] == '0.003'


def test_warn_on_large_errors_names_both():
    health = StreamHealth(LIMITS, now=0.0)
    health.accept(correction(0.006, 0.002), now=0.1)
    health.accept(correction(0.001, 0.02), now=0.2)
    report = health.report(now=0.5)
    assert report.level == WARN
    assert report.message == ('position error 6 mm over warn_position_error 5 mm; '
                              'orientation error 20 mrad over warn_orientation_error '
                              '10 mrad')
    # The next period has its own verdict.
    health.accept(correction(0.001, 0.002), now=0.6)
    assert health.report(now=1.0).level == OK


def test_warn_on_a_stale_stream_and_before_any_state():
    health = StreamHealth(LIMITS, now=0.0)
    assert health.report(now=0.5).level == OK
    report = health.report(now=1.5)
    assert (report.level, report.message) == (WARN, 'no joint state yet (1.5 s)')
    health.accept(correction(0.001, 0.001), now=2.0)
    assert health.report(now=2.5).level == OK
    assert health.report(now=3.0).level == OK
    report = health.report(now=3.25)
    assert (report.level, report.message) == (WARN, 'no usable joint state for 1.2 s')
    assert report.rate_hz == 0 and report.position_error == 0.001


def test_error_when_every_state_of_the_period_is_rejected():
    health = StreamHealth(LIMITS, now=0.0)
    health.accept(correction(0.001, 0.001), now=0.1)
    health.report(now=0.5)
    for _ in range(4):
        health.reject()
    report = health.report(now=1.0)
    assert (report.level, report.rejected, report.accepted) == (ERROR, 4, 0)
    assert report.message == 'all 4 joint states of the last 0.5 s rejected'
    # One usable state among rejected ones is not an error.
    health.reject()
    health.accept(correction(0.001, 0.001), now=1.2)
    report = health.report(now=1.5)
    assert (report.level, report.rejected, report.rejected_total) == (OK, 1, 5)


def test_stale_merged_states_warn_and_are_counted_apart_from_rejections():
    health = StreamHealth(LIMITS, now=0.0)
    health.accept(correction(0.001, 0.001), now=0.1)
    for _ in range(3):
        health.stale()
    report = health.report(now=0.5)
    assert (report.level, report.stale, report.rejected) == (WARN, 3, 0)
    assert report.message == ('3 joint states with a joint value older than '
                              'max_joint_age (a driver stopped?)')
    assert dict(report.values())['stale'] == '3'
    health.accept(correction(0.001, 0.001), now=0.6)
    report = health.report(now=1.0)
    assert (report.level, report.stale, report.stale_total) == (OK, 0, 3)
