# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""The DDS tests' domains: claimed apart from other runs, given back when a test ends."""

import fcntl

import conftest
from conftest import domain_lock_paths, domains_given_back_after, free_domain
import pytest


def locked_elsewhere(domain: int) -> bool:
    """Whether another open of the domain's lock file (another run) is refused."""
    with open(domain_lock_paths[domain], 'w') as stream:
        try:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(stream, fcntl.LOCK_UN)
        return False


def test_a_claimed_domain_is_held_until_given_back():
    with domains_given_back_after():
        first, second = free_domain(), free_domain()
        assert first != second
        assert locked_elsewhere(first) and locked_elsewhere(second)
        claims = conftest._held[-2:]
        # A claim made in a nested block goes with that block, the outer one stays.
        with domains_given_back_after():
            third = free_domain()
            inner = conftest._held[-1]
            assert third not in (first, second) and locked_elsewhere(third)
        assert inner.closed and not any(stream.closed for stream in claims)
    # Closed: the kernel has dropped the locks (another run may take the IDs at once,
    # so they are not probed again here).
    assert all(stream.closed for stream in claims)
    assert not any(stream in conftest._held for stream in claims + [inner])


def test_a_domain_given_back_is_not_taken_again_while_fresh_ones_are_left():
    if len(conftest.DOMAIN_IDS) - len(domain_lock_paths) < 10:
        pytest.skip('this run has used nearly every domain already')
    with domains_given_back_after():
        first = free_domain()
    with domains_given_back_after():
        again = [free_domain() for _ in range(5)]
    assert first not in again and len(set(again)) == 5
