"""The controller's domain schedule on its own: when it starts to walk, when a domain ends."""

from __future__ import annotations

import numpy as np

from controllers.domain_schedule import Mode, next_mode

SWINGS = (1.0, 0.0, -1.0, 0.0)  # left single support, double, right single support, double


def _tick(old: Mode, now=1.0, command=0.15, tau=0.5, touched=False) -> Mode:
    out = np.array(old[:], dtype=float)
    next_mode(old[:], now, command, tau, touched, SWINGS, 0.05, lambda v: min(v, 0.25), out)
    return Mode(out)


def _mode(**fields) -> Mode:
    mode = Mode(np.zeros(6))
    for k, v in fields.items():
        setattr(mode, k, v)
    return mode


def test_standing_it_starts_when_the_command_reaches_the_slowest_gait():
    standing = _mode(domain=3, walking=0.0, end_tau=1.0)
    assert _tick(standing, command=0.04).walking == 0.0
    started = _tick(standing, now=2.0, command=0.3)
    assert (started.walking, started.start_time, started.gait_velocity) == (1.0, 2.0, 0.25)
    assert started.domain == 3  # from the double support it stood in


def test_a_domain_ends_on_the_clock_or_at_a_touchdown_and_a_single_support_counts_a_step():
    walking = _mode(domain=0, walking=1.0, steps=4.0, gait_velocity=0.15, end_tau=1.0)
    np.testing.assert_array_equal(_tick(walking, tau=0.9)[:], walking[:])  # mid-domain: no change
    clock = _tick(walking, now=3.0, tau=1.0, command=0.2)
    assert (clock.domain, clock.start_time, clock.steps) == (1.0, 3.0, 5.0)
    assert (clock.end_tau, clock.gait_velocity) == (1.0, 0.2)
    early = _tick(walking, tau=0.8, touched=True)
    assert (early.domain, early.end_tau, early.steps) == (1.0, 0.8, 5.0)
    double = _tick(_mode(domain=3, walking=1.0, steps=5.0), tau=1.2)
    assert (double.domain, double.steps, double.end_tau) == (0.0, 5.0, 1.0)  # the cycle wraps
