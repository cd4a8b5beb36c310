"""Fixtures of the system tests.

``hosts``: two "hosts" on one machine (scripts/netns.sh: namespaces joined by a veth pair), made
for one test and taken down after it; the test is skipped where namespaces cannot be made (not
root, no iproute2). Tests elsewhere use the same helper directly: ``from rosutil import
two_hosts`` and ``with two_hosts("s1234") as h: ...``.
"""
import os

import pytest
from rosutil import netns_unavailable, two_hosts


@pytest.fixture
def hosts(request):
    """:class:`rosutil.Hosts` for this test (prefix: the test file's first letter and the pid)."""
    why = netns_unavailable()
    if why:
        pytest.skip(why)
    prefix = f"{request.path.stem.removeprefix('test_')[:1]}{os.getpid() % 100000}"
    with two_hosts(prefix) as h:
        yield h
